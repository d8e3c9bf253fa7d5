"""The file layer (alecsys_net/store): one envelope, one checkpoint-folder format, and
checkpoints that prove themselves: a flipped byte in any file of a mux checkpoint or of a
launched fleet's replication folder is refused by name before anything is loaded; binary,
non-UTF-8 and truncated documents are named errors, never tracebacks.  No processes here
(the end-to-end resumes are in test_recovery.py and test_recovery_launch.py)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from alecsys_net.deploy.fleet_checkpoint import FleetStore, Manifest, UnitMark
from alecsys_net.errors import CheckpointError, CliError, PopulationFileError
from alecsys_net.fleet.faults import MUX_ROLES, Kill, parse_kill
from alecsys_net.ics.inprocess import in_process_cs
from alecsys_net.ics.multiplexer import MuxTrainer, mux_params, run_mux
from alecsys_net.store import document
from alecsys_net.store.checkpoint import Checkpoint, CheckpointStore
from alecsys_net.store.folder import write_folder
from alecsys_net.store.persist import SavedState, load_population, save_population
from alecsys_net.testing import flip_byte

FLIPS = (0x01, 0x80)
"""Bits flipped at every position of the small files, at sampled positions of the others."""


def positions(path: Path, every: int = 1) -> list[int]:
    n = path.stat().st_size
    return sorted({*range(0, n, every), n - 1})


def refuses_every_flip(path: Path, load: Callable[[], object], every: int = 1) -> int:
    """Flip each chosen byte of ``path`` in turn: ``load`` must fail naming ``path``."""
    tried = 0
    for at in positions(path, every):
        for bit in FLIPS:
            good = flip_byte(path, at, bit)
            try:
                with pytest.raises((PopulationFileError, CliError)) as err:
                    load()
                assert path.name in str(err.value), (at, bit, str(err.value))
                assert "\n" not in str(err.value)
            finally:
                path.write_bytes(good)
            tried += 1
    load()  # and the untouched files load again
    return tried


# -- mux checkpoints --------------------------------------------------------------------

def mux_checkpoint(root: Path) -> CheckpointStore:
    params = mux_params(2, population=60)
    cs = in_process_cs(params, 5, partitions=2)
    record = run_mux(cs, MuxTrainer(2), 5, 120)
    state = cs.snapshot()
    store = CheckpointStore(root)
    store.write_meta({"task": "mux", "cycles": 200})
    store.write(Checkpoint(state.cycle, params, 5, SavedState.of(state),
                           [s.pop for s in cs.backend.slices], {},  # type: ignore[attr-defined]
                           record.astype("int8").tobytes()))
    return store


def test_mux_checkpoint_refuses_a_flipped_byte_in_every_file(tmp_path: Path) -> None:
    store = mux_checkpoint(tmp_path)
    ck = store.latest()
    assert ck.cycle == 120 and len(ck.slices) == 2
    latest = json.loads((tmp_path / "LATEST").read_text())
    assert sorted(latest["files"]) == ["coordinator.msgpack", "slice-0.msgpack",
                                       "slice-1.msgpack"]
    folder = store.latest_folder()
    tried = refuses_every_flip(tmp_path / "LATEST", store.latest)
    tried += refuses_every_flip(tmp_path / "run.json", lambda: store.read_meta({"task", "cycles"}))
    tried += refuses_every_flip(folder / "coordinator.msgpack", store.latest, every=7)
    tried += refuses_every_flip(folder / "slice-1.msgpack", store.latest, every=97)
    assert tried > 500


def test_mux_checkpoint_of_an_older_version_still_loads(tmp_path: Path) -> None:
    """LATEST once held only the folder's name and run.json had no seal: still read."""
    store = mux_checkpoint(tmp_path)
    name = store.latest_folder().name
    (tmp_path / "LATEST").write_text(name)
    (tmp_path / "run.json").write_text(json.dumps({"task": "mux", "cycles": 200}))
    assert store.latest().cycle == 120
    assert store.read_meta() == {"task": "mux", "cycles": 200}


def test_a_missing_checkpoint_file_is_named(tmp_path: Path) -> None:
    store = mux_checkpoint(tmp_path)
    (store.latest_folder() / "slice-0.msgpack").unlink()
    with pytest.raises(CheckpointError, match=r"slice-0\.msgpack: checkpoint file missing"):
        store.latest()


def test_a_copied_mux_folder_loads_from_the_copy(tmp_path: Path) -> None:
    store = mux_checkpoint(tmp_path / "a")
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    shutil.rmtree(tmp_path / "a")
    copy = CheckpointStore(tmp_path / "b", create=False)
    assert copy.latest().cycle == 120
    assert copy.slice_path(1).startswith(str(tmp_path / "b"))
    assert store.root != copy.root


@pytest.mark.parametrize("raw, message", [
    (b"\xff\xfe{}", "not UTF-8 text"), (b'{"task": "mu', "not JSON"), (b"[1, 2]", "JSON object"),
    (b"\x00" * 10, "not JSON"), (b"", "not JSON"), (b"[" * 100_000, "nested too deeply|not JSON")])
def test_bad_json_documents_are_named(tmp_path: Path, raw: bytes, message: str) -> None:
    path = tmp_path / "run.json"
    path.write_bytes(raw)
    with pytest.raises(PopulationFileError, match=message) as err:
        document.read_json(path)
    assert str(path) in str(err.value)


def test_reads_are_size_capped(tmp_path: Path) -> None:
    path = tmp_path / "run.json"
    path.write_bytes(b" " * (document.MAX_JSON + 1))
    with pytest.raises(PopulationFileError, match="larger than"):
        document.read_json(path)


def test_population_file_format_is_unchanged(tmp_path: Path) -> None:
    """The envelope writes the bytes the hand-written one did (old files load, and the
    population_sha256 of what they hold is the same)."""
    import msgpack

    cs = in_process_cs(mux_params(2, population=40), 2)
    pop = cs.population()
    save_population(tmp_path / "p.msgpack", pop)
    names = ("care1", "value1", "care2", "value2", "action", "strength", "gid", "active",
             "wins", "var_n", "var_mean", "var_m2", "birth")
    old = msgpack.packb({"format": "alecsys-population", "version": 1, "population": {
        "k": pop.k, "n": len(pop), "arrays": {n: getattr(pop, n).tobytes() for n in names}}},
        use_bin_type=True)
    assert (tmp_path / "p.msgpack").read_bytes() == old
    assert load_population(tmp_path / "p.msgpack").sha256() == pop.sha256()


# -- a launched fleet's replication folder ----------------------------------------------

def fleet_folder(root: Path) -> FleetStore:
    """A replication folder as the supervisor leaves it: a CS checkpoint folder, its journal,
    a world's journal and state, the manifest; then result.json."""
    store = FleetStore(root)
    folder = store.cs_folder("global", 7)
    cs = in_process_cs(mux_params(2, population=40), 2)
    save_population(root / "p", cs.population())
    write_folder(folder, {"coordinator.msgpack": b"coordinator" * 20,
                          "slice-0.msgpack": (root / "p").read_bytes()})
    (root / "p").unlink()
    store.append("cs.global", [("call", b"req%d" % i, b"rep%d" % i) for i in range(12)])
    store.append("world.0", [("step", b"s%d" % i, b"o%d" % i) for i in range(9)])
    m = Manifest(run="fleet-r0", pids=[1, 2], units={
        "cs.global": UnitMark(12, 7, folder=str(folder.resolve())),
        "world.0": UnitMark(9, 9, state=b"state", config={"size": 1.5})})
    store.write_manifest(m)
    document.write_json(root / "result.json", {"result": {}, "timing": {}})
    return store


def test_fleet_manifest_records_relative_folders_and_every_sha256(tmp_path: Path) -> None:
    store = fleet_folder(tmp_path / "r0")
    raw = document.read(tmp_path / "r0" / "manifest.msgpack", Manifest)
    mark = raw.units["cs.global"]
    assert mark.folder == "cs-global/ckpt-000000007"
    assert mark.files is not None and mark.journal_sha256 is not None
    assert sorted(mark.files) == ["coordinator.msgpack", "slice-0.msgpack"]
    assert len(mark.journal_sha256) == 64
    m = store.verify()
    assert m.units["cs.global"].folder == str((tmp_path / "r0" / mark.folder).resolve())


def test_fleet_folder_refuses_a_flipped_byte_in_every_file(tmp_path: Path) -> None:
    root = tmp_path / "r0"
    store = fleet_folder(root)
    folder = store.cs_folder("global", 7)
    tried = 0
    for path, every in ((root / "manifest.msgpack", 1), (root / "journal-cs.global.msgpack", 1),
                        (root / "journal-world.0.msgpack", 1), (root / "result.json", 1),
                        (folder / "coordinator.msgpack", 3), (folder / "slice-0.msgpack", 31)):
        tried += refuses_every_flip(path, store.verify, every)
    assert tried > 1000


def test_a_copied_fleet_folder_reads_from_the_copy(tmp_path: Path) -> None:
    fleet_folder(tmp_path / "a" / "r0")
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    shutil.rmtree(tmp_path / "a")
    m = FleetStore(tmp_path / "b" / "r0").verify()
    assert m.units["cs.global"].folder is not None
    assert m.units["cs.global"].folder.startswith(str((tmp_path / "b").resolve()))


def test_an_older_manifest_still_loads(tmp_path: Path) -> None:
    """Before checkpoints proved themselves: no seal, absolute folders, no sha256 fields."""
    import msgpack

    root = tmp_path / "r0"
    root.mkdir()
    (root / "manifest.msgpack").write_bytes(msgpack.packb({
        "format": "alecsys-fleet-manifest", "version": 1, "pids": [], "run": "x",
        "units": {"cs.g": {"journal": 0, "cycle": 3, "folder": "/elsewhere/ckpt",
                           "state": None, "config": None}}}, use_bin_type=True))
    m = FleetStore(root).verify()
    assert m.units["cs.g"].folder == "/elsewhere/ckpt" and m.units["cs.g"].files is None


def test_a_manifest_folder_may_not_leave_the_replication(tmp_path: Path) -> None:
    root = tmp_path / "r0"
    store = FleetStore(root)
    store.write_manifest(Manifest(units={"cs.g": UnitMark(folder="../../etc")}))
    with pytest.raises(CheckpointError, match="leaves the checkpoint folder"):
        store.read_manifest()


@pytest.mark.parametrize("unit", ["../../etc/passwd", "a/b", ".hidden", ""])
def test_a_manifest_unit_name_must_stay_in_the_folder(tmp_path: Path, unit: str) -> None:
    """A unit names its journal file: a name that would reach outside is refused."""
    store = FleetStore(tmp_path / "r0")
    store.write_manifest(Manifest(units={unit: UnitMark()}))
    with pytest.raises(PopulationFileError, match="not a plain name"):
        store.read_manifest()


# -- the one fault-injection grammar ------------------------------------------------------

def test_kill_grammar_is_shared_by_mux_and_launch(capsys: pytest.CaptureFixture[str]) -> None:
    assert parse_kill("worker:global.1@120") == Kill("worker.global.1", 120)
    assert parse_kill("environment@5") == Kill("environment", 5)
    assert parse_kill("worker:3@1300", MUX_ROLES) == Kill("worker.3", 1300)
    assert parse_kill("worker:3@1300", MUX_ROLES).name == "3"
    assert capsys.readouterr().err == ""
    assert parse_kill("1300:3", MUX_ROLES, legacy=True) == Kill("worker.3", 1300)
    err = capsys.readouterr().err
    assert "deprecated" in err and "--kill worker:3@1300" in err
    for bad, roles in (("1300:3", MUX_ROLES), ("coordinator:g@5", MUX_ROLES),
                       ("worker:g@5", MUX_ROLES), ("worker@5", None), ("nobody@5", None),
                       ("environment:x@5", None), ("worker:g.1@", None), ("", None)):
        with pytest.raises(CliError, match="--kill must be ROLE"):
            parse_kill(bad) if roles is None else parse_kill(bad, roles)


# -- through the command: one line, exit 2, no traceback ----------------------------------

def resume_fails(folder: Path, capsys: pytest.CaptureFixture[str]) -> str:
    from alecsys_net.cli.main import main

    assert main(["resume", str(folder)]) == 2
    out = capsys.readouterr()
    lines = out.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.err and out.out == "", out.err
    return lines[0]


@pytest.mark.parametrize("raw", [b"\x89PNG\r\n\x1a\n\x00\x00", b"\xff" * 64, b'{"task": "mux"',
                                 "{\"task\": \"m\u00fcx\"}".encode("latin-1"), b""])
def test_resume_of_a_bad_run_json_is_one_line(tmp_path: Path, raw: bytes,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "run.json").write_bytes(raw)
    assert str(tmp_path / "run.json") in resume_fails(tmp_path, capsys)


@pytest.mark.parametrize("name", ["manifest.msgpack", "journal-cs.global.msgpack",
                                  "journal-world.0.msgpack", "result.json"])
@pytest.mark.parametrize("damage", ["truncate", "binary", "latin-1"])
def test_resume_of_a_bad_fleet_file_is_one_line(tmp_path: Path, name: str, damage: str,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    fleet_folder(tmp_path / "r0")
    document.write_json(tmp_path / "run.json", {
        "format": "alecsys-fleet-run", "version": 1, "fleet_file": "fleet.yaml",
        "fleet_text": "run: x\n", "quick": True, "out": "out", "telemetry": False})
    path = tmp_path / "r0" / name
    data = path.read_bytes()
    path.write_bytes({"truncate": data[:len(data) * 2 // 3], "binary": bytes(range(256)),
                      "latin-1": "\u00e9t\u00e9".encode("latin-1") + data[3:]}[damage])
    assert str(path) in resume_fails(tmp_path, capsys)


# -- bytes of any kind: a named error or a load, nothing else -----------------------------

@pytest.fixture(scope="module")
def fuzz_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A mux checkpoint and a fleet replication folder, made once for every example."""
    root = tmp_path_factory.mktemp("store-fuzz")
    mux_checkpoint(root / "mux")
    fleet_folder(root / "fleet" / "r0")
    return root


@st.composite
def damaged(draw: st.DrawFn, valid: bytes) -> bytes:
    """``valid`` with bytes flipped, inserted or deleted and the tail cut, or any bytes."""
    if draw(st.integers(0, 4)) == 0:
        return draw(st.binary(max_size=400))
    data = bytearray(valid)
    for _ in range(draw(st.integers(1, 3))):
        pos = draw(st.integers(0, max(0, len(data) - 1)))
        op = draw(st.integers(0, 3))
        if op == 0 and data:
            data[pos] ^= draw(st.integers(1, 255))
        elif op == 1:
            data.insert(pos, draw(st.integers(0, 255)))
        elif op == 2 and data:
            del data[pos]
        else:
            data = data[:pos]
    return bytes(data)


def loads_or_names(path: Path, data: bytes, load: Callable[[], object]) -> None:
    good = path.read_bytes()
    path.write_bytes(data)
    try:
        load()
    except PopulationFileError as err:
        assert len(str(err)) > 8 and "\n" not in str(err)
    finally:
        path.write_bytes(good)


@settings(max_examples=300, deadline=None, database=None)
@given(data=st.data())
def test_checkpoint_files_of_any_bytes(fuzz_root: Path, data: st.DataObject) -> None:
    """300 damaged or arbitrary versions of each kind of file (a load or a named error)."""
    root = fuzz_root
    mux = CheckpointStore(root / "mux", create=False)
    fleet = FleetStore(root / "fleet" / "r0")
    name = mux.latest_folder().name
    path, load = data.draw(st.sampled_from([
        (root / "mux" / "run.json", lambda: mux.read_meta({"task", "cycles"})),
        (root / "mux" / "LATEST", mux.latest),
        (root / "mux" / name / "coordinator.msgpack", mux.latest),
        (root / "fleet" / "r0" / "manifest.msgpack", fleet.verify),
        (root / "fleet" / "r0" / "journal-world.0.msgpack", fleet.verify),
        (root / "fleet" / "r0" / "result.json", fleet.verify)]))
    loads_or_names(path, data.draw(damaged(path.read_bytes())), load)


# -- files written before the codec held the documents ------------------------------------

OLD = Path(__file__).parent / "fixtures" / "store-v1"
"""Written by the hand-made envelopes of commit a35a0e4 (before store documents were codec
documents): a population file, a checkpoint file, a mux run's folder, a fleet's replication
folder (coordinator checkpoint, journal, sealed manifest)."""
OLD_SHA = "b1d1a61963f6dbf252dd664cf4278add8f879dffed3025a57a6aecb105bbfe93"


def test_files_of_the_old_writers_still_read(tmp_path: Path) -> None:
    from alecsys_net.deploy.fleet_checkpoint import read_cs_checkpoint
    from alecsys_net.store.persist import load_checkpoint

    assert load_population(OLD / "population.msgpack").sha256() == OLD_SHA
    cs = load_checkpoint(OLD / "checkpoint.msgpack")
    assert cs.state.cycle == 40 and cs.population().sha256() == OLD_SHA
    ck = CheckpointStore(OLD / "mux-run", create=False).latest()
    assert (ck.cycle, len(ck.slices), len(ck.record)) == (40, 2, 40)
    shutil.copytree(OLD / "fleet-r0", tmp_path / "r0")  # reading cuts the journal
    m = FleetStore(tmp_path / "r0").verify()
    assert m.run == "fixture-r0" and m.units["cs.global"].files is not None
    folder = m.units["cs.global"].folder
    assert folder is not None
    held = read_cs_checkpoint(folder, cs.params, 3, 2)
    assert (held.seq, held.state.cycle, held.frozen) == (1, 40, False)


def test_a_later_parameter_is_kept_only_when_it_is_not_its_default(tmp_path: Path) -> None:
    """`motor_tag` came after the first checkpoints: at its default a file keeps the old
    bytes (below); changed, it is written and read back."""
    from alecsys_net.store.persist import load_checkpoint, save_checkpoint

    cs = load_checkpoint(OLD / "checkpoint.msgpack")
    assert "motor_tag" not in cs.params.to_mapping()
    cs.params = cs.params.replace(motor_tag=False)
    save_checkpoint(tmp_path / "c.msgpack", cs)
    assert load_checkpoint(tmp_path / "c.msgpack").params.motor_tag is False


def test_the_writers_still_write_the_old_bytes(tmp_path: Path) -> None:
    """Same documents, same bytes: the codec's envelope and key order are the old files'."""
    from alecsys_net.store.persist import load_checkpoint, save_checkpoint

    cs = load_checkpoint(OLD / "checkpoint.msgpack")
    save_population(tmp_path / "p.msgpack", cs.population())
    save_checkpoint(tmp_path / "c.msgpack", cs)
    assert (tmp_path / "p.msgpack").read_bytes() == (OLD / "population.msgpack").read_bytes()
    assert (tmp_path / "c.msgpack").read_bytes() == (OLD / "checkpoint.msgpack").read_bytes()
    ck = CheckpointStore(OLD / "mux-run", create=False).latest()
    CheckpointStore(tmp_path / "run").write(ck)
    name = "ckpt-0000000040/coordinator.msgpack"
    assert (tmp_path / "run" / name).read_bytes() == (OLD / "mux-run" / name).read_bytes()
    shutil.copytree(OLD / "fleet-r0", tmp_path / "r0")
    store = FleetStore(tmp_path / "r0")
    store.write_manifest(store.read_manifest())
    assert (tmp_path / "r0" / "manifest.msgpack").read_bytes() == \
        (OLD / "fleet-r0" / "manifest.msgpack").read_bytes()


def test_a_launch_run_json_of_the_old_writer_reads_and_a_bad_one_is_named(
        tmp_path: Path) -> None:
    from alecsys_net.deploy.launcher import read_run_meta
    from alecsys_net.deploy.startup import LaunchError

    old = {"format": "alecsys-fleet-run", "version": 1, "fleet_file": "fleet.yaml",
           "fleet_text": "run: x\n", "quick": True, "out": "results", "telemetry": False}
    document.write_json(tmp_path / "run.json", old)  # as the launcher wrote it before
    meta = read_run_meta(tmp_path)
    assert (meta.fleet_text, meta.quick, meta.telemetry) == ("run: x\n", True, False)
    assert meta.out == str((tmp_path / "results").resolve())
    document.write_json(tmp_path / "run.json", {**old, "version": 2})
    with pytest.raises(LaunchError, match=r"run\.json: unsupported launched fleet's run\.json "
                                          r"version 2"):
        read_run_meta(tmp_path)
    document.write_json(tmp_path / "run.json", {**old, "quick": "yes"})
    with pytest.raises(LaunchError, match=r"run\.json: .*quick: expected bool, got str"):
        read_run_meta(tmp_path)
