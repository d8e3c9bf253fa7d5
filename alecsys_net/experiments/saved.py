"""Saved runs: each classifier system's final state per run, and runs that start from them.

`--save-populations DIR` writes, per run, ``DIR/CONFIG/run-R/CS.msgpack`` (a checkpoint:
rules, strengths, parameters, seed and coordinator state, `store.persist`) and ``CS.json``
beside it: what made it (configuration, run, seeds, profile, command line), its hash, and
how far the run had got (phases done, the effector's random state).  A configuration's
``initial: {cs: FILE}`` starts that classifier system from such a file; when the file has its
JSON, the run also continues the phase count (the world's seeds) and the effector, so a run
split where its world restarts equals the uninterrupted run (docs/python-api.md).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from alecsys_net.errors import ConfigError
from alecsys_net.experiments.agents import Agent, CSBuilder, Effector
from alecsys_net.ics.classifier_system import ClassifierSystem
from alecsys_net.ics.learning import LearningCS
from alecsys_net.ics.params import ICSParams
from alecsys_net.store.persist import load_checkpoint, save_checkpoint

__all__ = ["Continuation", "InitialBuilder", "SaveTo", "continuation", "provenance", "save_run"]

FORMAT = "alecsys-saved-cs"
AGENT_NAMES = {"play-cs": "global"}
"""Builder names that differ from the configuration's CS name (`agents.build_agent`)."""


@dataclass(frozen=True, slots=True)
class Continuation:
    """Where a run picks up: how many phases came before, and the effector's random state."""

    phases_done: int = 0
    effector: dict[str, Any] | None = None


@dataclass(slots=True)
class SaveTo:
    """Where a run's final classifier systems go, and what made them."""

    folder: Path
    provenance: dict[str, Any] = field(default_factory=dict)


def provenance(argv: list[str], **extra: Any) -> dict[str, Any]:
    """What made a saved run: the command line, the version, and what the caller adds
    (engine, profile)."""
    import shlex

    from alecsys_net import __version__

    return {"command": shlex.join(["alecsys", *argv]), "version": __version__, **extra}


def sidecar(path: str | Path) -> Path:
    return Path(path).with_suffix(".json")


@runtime_checkable
class SavesItself(Protocol):
    """A classifier system held elsewhere (a launched coordinator) that writes its own file."""

    def save_checkpoint(self, path: str | Path) -> None: ...


def save_run(save: SaveTo, config_name: str, run: int, run_seed: int, agent: Agent,
             done: Continuation) -> dict[str, str]:
    """Every classifier system of the agent, with its JSON; returns the files written."""
    folder = save.folder / config_name / f"run-{run}"
    written = {}
    for name, cs in agent.classifier_systems():
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{name}.msgpack"
        if isinstance(cs, ClassifierSystem):
            save_checkpoint(path, cs)
        elif isinstance(cs, SavesItself):  # a deployed CS saves through its coordinator
            cs.save_checkpoint(path)
        else:
            raise ConfigError(f"{name}: this classifier system cannot save its population")
        saved = load_checkpoint(path)  # what the file holds, whoever wrote it
        meta = {"format": FORMAT, "cs": name, "config": config_name, "run": run,
                "run_seed": run_seed, "seed": saved.seed, "params": saved.params.to_mapping(),
                "population_sha256": saved.population().sha256(), "cycle": saved.state.cycle,
                "phases_done": done.phases_done, "effector": done.effector, **save.provenance}
        sidecar(path).write_text(json.dumps(meta, indent=1) + "\n")
        written[name] = str(path)
    return written


def continuation(initial: dict[str, str]) -> Continuation:
    """The run's position from the JSON of the first initial file that has one."""
    for path in initial.values():
        meta_path = sidecar(path)
        if not meta_path.exists():
            continue
        try:
            meta = json.loads(meta_path.read_text())
            return Continuation(int(meta["phases_done"]), meta.get("effector"))
        except (OSError, ValueError, KeyError, TypeError) as err:
            raise ConfigError(f"{meta_path}: not the JSON of a saved classifier system "
                              f"({type(err).__name__}: {err})") from err
    return Continuation()


def effector_state(effector: Effector) -> dict[str, Any]:
    return dict(effector.rng.bit_generator.state)


def restore_effector(effector: Effector, state: dict[str, Any] | None) -> None:
    if state is not None:
        effector.rng.bit_generator.state = state


class InitialBuilder:
    """A CSBuilder that loads the classifier systems named in ``initial`` from their files
    (on the same engine) and builds the others fresh."""

    def __init__(self, engine: CSBuilder, initial: dict[str, str]) -> None:
        self.engine = engine
        self.initial = initial

    def build(self, params: ICSParams, seed: int, name: str = "cs") -> LearningCS:
        path = self.initial.get(AGENT_NAMES.get(name, name))
        if path is None:
            return self.engine.build(params, seed, name)
        load = getattr(self.engine, "load", None)
        if load is None:
            raise ConfigError(f"initial {name}: this engine cannot start from a saved file")
        cs: LearningCS = load(path, name=name)
        # A fleet's coordinator (deploy's FleetEngine) was checked against the file at launch.
        if isinstance(cs, ClassifierSystem) and cs.params.k != params.k:
            cs.close()
            raise ConfigError(f"initial {name}: {path} holds rules of k={cs.params.k}, this "
                              f"configuration's {name} needs k={params.k}")
        return cs
