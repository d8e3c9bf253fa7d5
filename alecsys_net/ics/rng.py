"""Counter-based randomness: every draw is a pure function of (seed, stream, cycle, id, index).

This is what makes a run identical whatever the partitioning (docs/design.md section 3):
a rule's bid noise or a child's mutation never depends on which worker holds the rule or where
it sits in an array.  The mixer is splitmix64's finaliser applied to a running combination of
the words.
"""

from __future__ import annotations

from enum import IntEnum
from functools import lru_cache
from statistics import NormalDist

import numpy as np
from numpy.typing import NDArray

_MASK64 = (1 << 64) - 1
_GOLDEN = 0x9E3779B97F4A7C15
_TWO_POW_MINUS_53 = 1.0 / (1 << 53)
_GOLDEN_U64 = np.uint64(_GOLDEN)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2_INT = 0x94D049BB133111EB
_M2 = np.uint64(_M2_INT)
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
    COVER = 10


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


@lru_cache(maxsize=256)
def _stream_key(seed: int, stream: int) -> int:
    return _mix_int(_mix_int(seed + _GOLDEN) ^ (stream * _GOLDEN))


def base_key(seed: int, stream: Stream, cycle: int) -> int:
    """Combine the scalar words once; per-id words are mixed in vectorised afterwards."""
    return _mix_int(_stream_key(seed, int(stream)) ^ ((cycle & _MASK64) * 0xD1B54A32D192ED03))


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


_NORMAL_TABLE_BITS = 16
_NORMAL_SHIFT = np.uint64(64 - _NORMAL_TABLE_BITS)


@lru_cache(maxsize=1)
def _normal_table() -> NDArray[np.float64]:
    """Standard-normal quantiles at the midpoints of 2^16 equal-probability cells."""
    n = 1 << _NORMAL_TABLE_BITS
    inv = NormalDist().inv_cdf
    return np.array([inv((i + 0.5) / n) for i in range(n)])


def id_salt(ids: NDArray[np.int64]) -> NDArray[np.uint64]:
    """A fixed 64-bit hash per id, computed once per rule so that per-cycle draws are cheap."""
    return _mix_array(ids.astype(np.uint64) * _GOLDEN_U64)


@lru_cache(maxsize=1)
def normal_table_list() -> list[float]:
    """The same quantile table as a Python list, for scalar code paths."""
    return _normal_table().tolist()


def normal_salted_scalar(key: int, salt: int) -> float:
    """Exactly `normal_salted` for one id, in Python integers (uint64 arithmetic mod 2^64)."""
    return normal_table_list()[(((salt ^ key) * _M2_INT) & _MASK64) >> (64 - _NORMAL_TABLE_BITS)]


def normal_salted_scalars(key: int, salts: list[int]) -> list[float]:
    """`normal_salted_scalar` for a few ids at once (the bids of a small trigger set)."""
    table, shift = normal_table_list(), 64 - _NORMAL_TABLE_BITS
    return [table[(((salt ^ key) * _M2_INT) & _MASK64) >> shift] for salt in salts]


def normal_salted(key: int, salt: NDArray[np.uint64]) -> NDArray[np.float64]:
    """Standard normal per (key, id), from the ids' salts: inverse CDF of the top 16 bits of
    one multiplicative hash, by table look-up.

    The bid noise is drawn every cycle for every triggered rule, so it must be cheap; 2^16
    quantiles (tails cut at about 4.3 sigma) are plenty for auction noise.
    """
    bits = (salt ^ np.uint64(key)) * _M2
    return _normal_table()[(bits >> _NORMAL_SHIFT).astype(np.intp)]


def normal(key: int, ids: NDArray[np.int64]) -> NDArray[np.float64]:
    """`normal_salted` for ids whose salts are not at hand."""
    return normal_salted(key, id_salt(ids))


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
