"""Counter-based randomness: every draw is a pure function of (seed, stream, cycle, id, index).

This is what makes a run identical whatever the partitioning (DESIGN.md section 3): a rule's bid
noise or a child's mutation never depends on which worker holds the rule or where it sits in an
array.  The mixer is splitmix64's finaliser applied to a running combination of the words.
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np
from numpy.typing import NDArray

_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_TWO_POW_MINUS_53 = 1.0 / (1 << 53)
_TWO_POW_MINUS_32 = 1.0 / (1 << 32)
_TWO_PI_POW_MINUS_32 = 2.0 * np.pi / (1 << 32)
_GOLDEN_U64 = np.uint64(_GOLDEN)
_U64_32 = np.uint64(32)
_LOW32 = np.uint64(0xFFFFFFFF)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)


class Stream(IntEnum):
    """Independent random streams; each purpose draws from its own."""

    INIT = 1
    BID_NOISE = 2
    SELECT = 3
    PAIR = 4
    CROSSOVER_POINT = 5
    MUTATION = 6
    MUTESPEC = 7
    TASK = 8
    REPLACE_TIE = 9


def _mix_int(x: int) -> int:
    """splitmix64 finaliser on a Python int (for the scalar part of a key)."""
    x &= _MASK64
    x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & _MASK64
    x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & _MASK64
    return x ^ (x >> 31)


def _mix_array(x: NDArray[np.uint64]) -> NDArray[np.uint64]:
    """splitmix64 finaliser, vectorised (uint64 arithmetic wraps modulo 2^64)."""
    x = x ^ (x >> _S30)
    x = x * _M1
    x = x ^ (x >> _S27)
    x = x * _M2
    return x ^ (x >> _S31)


def base_key(seed: int, stream: Stream, cycle: int) -> int:
    """Combine the scalar words once; per-id words are mixed in vectorised afterwards."""
    h = _mix_int(seed + _GOLDEN)
    h = _mix_int(h ^ (int(stream) * _GOLDEN))
    return _mix_int(h ^ ((cycle & _MASK64) * 0xD1B54A32D192ED03))


def hash_ids(key: int, ids: NDArray[np.int64], index: int = 0) -> NDArray[np.uint64]:
    """64 random bits per id: a pure function of (key, id, index)."""
    x = ids.astype(np.uint64) * np.uint64(_GOLDEN) ^ np.uint64(key)
    x = _mix_array(x)
    if index:
        x = _mix_array(x ^ np.uint64((index * 0xD6E8FEB86659FD93) & _MASK64))
    return x


def uniform(key: int, ids: NDArray[np.int64], index: int = 0) -> NDArray[np.float64]:
    """Uniform in (0, 1] (never 0, so that log() is safe)."""
    bits = hash_ids(key, ids, index) >> np.uint64(11)
    return (bits.astype(np.float64) + 1.0) * _TWO_POW_MINUS_53


def normal(key: int, ids: NDArray[np.int64]) -> NDArray[np.float64]:
    """Standard normal via Box-Muller on the two 32-bit halves of one hash per id.

    One hash instead of two keeps the per-cycle bid noise cheap; 32 bits per uniform are
    plenty for noise.
    """
    bits = _mix_array(ids.astype(np.uint64) * _GOLDEN_U64 ^ np.uint64(key))
    u1 = ((bits >> _U64_32).astype(np.float64) + 1.0) * _TWO_POW_MINUS_32
    u2 = (bits & _LOW32).astype(np.float64) * _TWO_PI_POW_MINUS_32
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(u2)


def uniform_grid(key: int, ids: NDArray[np.int64], width: int) -> NDArray[np.float64]:
    """A (len(ids), width) matrix of uniforms in (0, 1]: one per (id, position) pair."""
    ids64 = ids.astype(np.uint64)[:, None]
    cols = np.arange(1, width + 1, dtype=np.uint64)[None, :]
    x = _mix_array(ids64 * np.uint64(_GOLDEN) ^ np.uint64(key))
    x = _mix_array(x ^ cols * np.uint64(0xD6E8FEB86659FD93))
    return ((x >> np.uint64(11)).astype(np.float64) + 1.0) * _TWO_POW_MINUS_53


def scalar_uniform(seed: int, stream: Stream, cycle: int, word: int = 0) -> float:
    """One uniform in (0, 1] for decisions the coordinator makes (pairing, crossover points)."""
    return float(uniform(base_key(seed, stream, cycle), np.array([word], dtype=np.int64))[0])


def scalar_int(seed: int, stream: Stream, cycle: int, word: int, n: int) -> int:
    """A uniform integer in [0, n)."""
    return min(int(scalar_uniform(seed, stream, cycle, word) * n), n - 1)
