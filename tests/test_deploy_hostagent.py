"""The host agent's checks, without Zenoh: what it refuses to start, and what it refuses to
stage (checkpoint files for replacements: names, order, size, sha256)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

from alecsys_net.codec import decode, encode
from alecsys_net.transport import Sample
from deploy.hostagent import HostAgent
from deploy.messages import HostErrorReply, SpawnRequest, StagedReply, StageRequest

AUTH = {"user": "fleet", "password": "s3cret", "usrpwd_dictionary_file": "/x/users.txt"}


def ask(handler: Any, msg: Any) -> Any:
    return decode(handler(Sample("k", encode(msg))), (HostErrorReply, StagedReply))


def test_spawn_refuses_other_commands_and_other_access_control(tmp_path: Path) -> None:
    agent = HostAgent("b", None, AUTH, tmp_path)
    reply = decode(agent.spawn(Sample("k", encode(SpawnRequest("r-r0", "x", ["launch", "f"],
                                                               sorted(AUTH))))),
                   HostErrorReply)
    assert "may only start" in reply.reason
    reply = decode(agent.spawn(Sample("k", encode(SpawnRequest("r-r0", "worker.g.0",
                                                               ["worker"], [])))),
                   HostErrorReply)
    assert "access control sets nothing" in reply.reason and "ALECSYS_ZENOH_SECURITY" in \
        reply.reason and "s3cret" not in reply.reason
    assert agent.runs == {}


def stage(agent: HostAgent, file: str, offset: int, data: bytes, whole: bytes,
          folder: str = "cs-g/ckpt-000000001") -> Any:
    return ask(agent.stage, StageRequest("r-r0", folder, file, offset, len(whole),
                                         hashlib.sha256(whole).hexdigest(), data))


def test_stage_writes_whole_checked_files_only(tmp_path: Path) -> None:
    agent = HostAgent("b", None, None, tmp_path)
    whole = b"abcdefgh"
    first = stage(agent, "slice-0.msgpack", 0, whole[:5], whole)
    assert isinstance(first, StagedReply)
    target = Path(first.path) / "slice-0.msgpack"
    assert not target.exists(), "visible before it is complete"
    gap = stage(agent, "slice-0.msgpack", 6, whole[6:], whole)
    assert isinstance(gap, HostErrorReply) and "5 bytes staged" in gap.reason
    assert isinstance(stage(agent, "slice-0.msgpack", 5, whole[5:], whole), StagedReply)
    assert target.read_bytes() == whole
    assert Path(first.path).is_relative_to(tmp_path)
    bad = ask(agent.stage, StageRequest("r-r0", "cs-g/c", "f", 0, 3, "0" * 64, b"abc"))
    assert isinstance(bad, HostErrorReply) and "sha256" in bad.reason
    assert not (tmp_path / "r-r0" / "cs-g" / "c" / "f").exists()
    for folder, file in (("../etc", "f"), ("cs-g/ckpt", "../../x"), ("/abs", "f"),
                         ("a/b/c/d", "f"), ("cs-g", ".hidden")):
        bad = stage(agent, file, 0, b"x", b"x", folder=folder)
        assert isinstance(bad, HostErrorReply), (folder, file)
    agent.stop_run("r-r0")  # no processes: still removes its staged files
    assert not (tmp_path / "r-r0").exists()
