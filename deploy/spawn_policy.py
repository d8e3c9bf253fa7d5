"""What a host agent agrees to start: checked as strictly as a fleet file.

A spawn request is a sub-command and its options, sent over Zenoh by whoever reaches the
agent.  The agent is not a remote shell, so it accepts only:

- the sub-commands ``worker``, ``coordinator``, ``env-service`` and ``experiment-run`` (one
  run of a built-in experiment, named, never a file: `deploy.spread`), each with an allow-list of
  flags (exact spellings: no ``--flag=value``, no argparse abbreviations);
- run and role names by the fleet file's run-name grammar (one key chunk, no ``/``, not ``.``
  or ``..``);
- every value checked by kind (integer, endpoint, topology, JSON object, a trainer...), never
  starting with ``-`` (no option smuggled in as a value);
- every path inside the agent's work folder: a relative path is taken inside the run's
  logs folder there (``<run>/logs``), and the resolved path (symlinks followed, ``..``
  refused outright) must stay under the work folder.

:func:`check_spawn` returns the argument vector to run, with paths made absolute, or raises
:class:`SpawnRefused` with the reason the agent answers and logs.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable
from pathlib import Path

from alecsys_net.deploy.schema import BENCH, ENDPOINT, RUN_NAME
from alecsys_net.errors import AlecsysError
from alecsys_net.experiments.spec import builtin_names
from alecsys_net.net.transport import RECEIVES
from alecsys_net.robot_bridge.robot_model import LESIONS
from alecsys_net.robot_bridge.trainers import TRAINERS

MAX_ARGV = 4096
"""Most arguments in one request (a worker of a large torus has a few dozen)."""
MAX_ARG = 64 * 1024
"""Longest single argument (the parameters' JSON is the longest, about 1 KiB)."""


class SpawnRefused(AlecsysError):
    """A spawn request the agent will not run, with the reason it answers."""


Check = Callable[[str, "_Context"], str]


class _Context:
    def __init__(self, work: Path, run: str) -> None:
        self.work = work.resolve()
        self.run_dir = self.work / run / "logs"


def check_name(text: object, what: str) -> str:
    """A run or role name: the fleet file's run-name grammar, and not ``.`` or ``..``."""
    if not isinstance(text, str) or not RUN_NAME.fullmatch(text) or text in (".", "..") \
            or len(text) > 128:
        raise SpawnRefused(f"{what} {text!r} is not a name ([A-Za-z0-9_.-]+, at most 128)")
    return text


def _name(value: str, ctx: _Context) -> str:
    return check_name(value, "name")


def _int(value: str, ctx: _Context) -> str:
    if not re.fullmatch(r"[0-9]{1,20}", value):
        raise SpawnRefused(f"{value!r} is not a non-negative integer")
    return value


def _number(value: str, ctx: _Context) -> str:
    if not re.fullmatch(r"[0-9]{1,9}(\.[0-9]{1,9})?", value) or float(value) <= 0:
        raise SpawnRefused(f"{value!r} is not a positive number")
    return value


def check_endpoint(value: str, what: str = "endpoint") -> str:
    """``tcp|udp|tls/HOST:PORT`` with a port in 1..65535."""
    m = ENDPOINT.fullmatch(value)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise SpawnRefused(f"{what} {value!r} is not a Zenoh endpoint like tcp/10.0.0.2:7447")
    return value


def _scale(value: str, ctx: _Context) -> str:
    """A positive decimal as Python prints a float (``repr``: up to 17 digits), no exponent."""
    if not re.fullmatch(r"[0-9]{1,3}\.[0-9]{1,17}", value) or float(value) <= 0:
        raise SpawnRefused(f"{value!r} is not a positive decimal like 0.05")
    return value


def _endpoint(value: str, ctx: _Context) -> str:
    return check_endpoint(value)


def _topology(value: str, ctx: _Context) -> str:
    if not re.fullmatch(r"(tree:[0-9]{1,4}|torus:[0-9]{1,4}x[0-9]{1,4}|star)", value):
        raise SpawnRefused(f"{value!r} is not a topology (tree:F, torus:RxC or star)")
    return value


def _json_object(value: str, ctx: _Context) -> str:
    try:
        doc = json.loads(value)
    except ValueError:
        doc = None
    if not isinstance(doc, dict):
        raise SpawnRefused("--params-json is not a JSON object")
    return value


def _choice(options: tuple[str, ...] | frozenset[str] | dict[str, object]) -> Check:
    def check(value: str, ctx: _Context) -> str:
        if value not in options:
            raise SpawnRefused(f"{value!r} is not one of {', '.join(sorted(options))}")
        return value
    return check


_SERIAL = re.compile(r"/dev/(tty[A-Za-z0-9]+|pts/[0-9]+|rfcomm[0-9]+)")
"""Serial devices (``/dev/serial/by-id/...`` links resolve to one of these)."""


def _robot_port(value: str, ctx: _Context) -> str:
    """The bench robot, a serial device, or a pyserial network URL."""
    if value == BENCH or re.fullmatch(r"(socket|rfc2217)://[A-Za-z0-9_.\-]+:[0-9]{1,5}", value):
        return value
    if value.startswith("/dev/") and ".." not in Path(value).parts \
            and _SERIAL.fullmatch(str(Path(value).resolve())):
        return value
    raise SpawnRefused(f"robot port {value!r}: not bench, a serial device (/dev/tty*) or "
                       f"socket://HOST:PORT")


def confined(value: str, ctx: _Context) -> str:
    """A path inside the agent's work folder (relative ones inside the run's folder there),
    resolved: no ``..``, no symlink out, no absolute path elsewhere."""
    raw = Path(value)
    if not value or ".." in raw.parts or "\0" in value:
        raise SpawnRefused(f"path {value!r}: '..' and empty paths are refused")
    path = (raw if raw.is_absolute() else ctx.run_dir / raw).resolve()
    if not path.is_relative_to(ctx.work):
        raise SpawnRefused(f"path {value!r} is outside the agent's work folder {ctx.work}")
    return str(path)


_COMMON: dict[str, tuple[Check, int]] = {
    "--run": (_name, 1), "--listen": (_endpoint, 1), "--low-latency": (_name, 0),
    "--startup-timeout": (_number, 1),
}
_CS = {"--cs": (_name, 1), "--topology": (_topology, 1), "--seed": (_int, 1),
       "--params-json": (_json_object, 1)}
FLAGS: dict[str, dict[str, tuple[Check, int]]] = {
    "worker": {**_COMMON, **_CS, "--index": (_int, 1), "--workers": (_int, 1),
               "--connect": (_endpoint, -1), "--slice": (confined, 1),
               "--receive": (_choice(RECEIVES), 1), "--first-partition": (_int, 1)},
    "coordinator": {**_COMMON, **_CS, "--workers-at": (_endpoint, -1),
                    "--restore": (confined, 1), "--receive": (_choice(RECEIVES), 1),
                    "--hold-slice": (_name, 0)},
    "env-service": {**_COMMON, "--slots": (_int, 1), "--robot-port": (_robot_port, 1),
                    "--trainer": (_choice(tuple(TRAINERS)), 1),
                    "--lesion": (_choice(tuple(LESIONS)), 1), "--frames-log": (confined, 1)},
    "experiment-run": {"--run": (_name, 1), "--connect": (_endpoint, 1),
                       "--experiment": (_choice(tuple(builtin_names())), 1),
                       "--config": (_name, 1), "--index": (_int, 1), "--seed": (_int, 1),
                       "--scale": (_scale, 1), "--profile": (_choice(("paper", "tuned")), 1),
                       "--role": (_name, 1)},
}
"""Per sub-command: flag -> (value check, number of values; -1: one or more)."""


def check_spawn(argv: object, run: str, work: Path) -> list[str]:
    """The checked argument vector (paths absolute inside ``work``), or SpawnRefused."""
    if not isinstance(argv, list) or not argv or not all(isinstance(a, str) for a in argv):
        raise SpawnRefused("argv must be a non-empty list of strings")
    if len(argv) > MAX_ARGV or any(len(a) > MAX_ARG for a in argv):
        raise SpawnRefused(f"argv too long (at most {MAX_ARGV} arguments of {MAX_ARG} bytes)")
    command, rest = argv[0], argv[1:]
    flags = FLAGS.get(command)
    if flags is None:
        raise SpawnRefused(f"may only start {', '.join(FLAGS)}, not {command!r}")
    ctx = _Context(work, check_name(run, "run"))
    out, i = [command], 0
    while i < len(rest):
        flag = rest[i]
        if flag not in flags:
            raise SpawnRefused(f"{command}: flag {flag!r} is not allowed (allowed: "
                               f"{', '.join(sorted(flags))})")
        check, count = flags[flag]
        values = _values(rest, i + 1, count, f"{command} {flag}")
        try:
            out += [flag, *(check(v, ctx) for v in values)]
        except SpawnRefused as err:
            raise SpawnRefused(f"{command} {flag}: {err}") from None
        i += 1 + len(values)
    return out


def _values(rest: list[str], start: int, count: int, what: str) -> list[str]:
    """The ``count`` values after a flag (-1: every one up to the next flag, at least one)."""
    end = start
    while end < len(rest) and not rest[end].startswith("-") and (count < 0 or
                                                                 end - start < count):
        end += 1
    if (count >= 0 and end - start != count) or (count < 0 and end == start):
        raise SpawnRefused(f"{what}: expects {count if count >= 0 else 'one or more'} "
                           f"value(s), none may start with '-'")
    return rest[start:end]
