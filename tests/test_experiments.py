"""Architectures, experiment files, the runner and its report (issue 4)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from alecsys_net.cli.experiment import scaled
from alecsys_net.cli.main import main
from alecsys_net.errors import ConfigError
from alecsys_net.experiments.agents import DEFAULT_PARAMS, play_encoder, rule_length
from alecsys_net.experiments.runner import params_of, run_experiment, run_one, signal_verdict
from alecsys_net.experiments.spec import parse_experiment, resolve
from alecsys_net.world.encoding import encode_play
from alecsys_net.world.sensors import Region, Sensors


def test_rule_lengths_are_the_papers() -> None:
    assert rule_length(DEFAULT_PARAMS["global"]) == 27  # monolithic
    assert rule_length(DEFAULT_PARAMS["play"]) == 15  # CS-play
    assert rule_length(DEFAULT_PARAMS["hide"]) == 18  # CS-hide
    assert rule_length(DEFAULT_PARAMS["switch"]) == 6  # CS-switch
    table1 = resolve("table1")
    assert {rule_length(c.cs["global"]) for c in table1.configs if c.cs} == {18}


def test_play_cs_detector_message_fits_its_k() -> None:
    """k = 6 (Table 1) pads Fig. 11a's 5-bit message; k = 5 (CS-play's 15-bit rules) takes it
    as it is, so its conditions see the light bits where they are."""
    sensors = Sensors(Region.LEFT, True, Region.NOT_SEEN, True, False)
    table1 = DEFAULT_PARAMS["play-cs"]
    assert play_encoder(table1)(sensors) == encode_play(sensors) << 1
    assert play_encoder(table1.replace(k=5, tag_bits=0))(sensors) == encode_play(sensors)


def test_builtin_experiments_parse() -> None:
    t1, t3 = resolve("table1"), resolve("table3")
    names1 = [c.name for c in t1.configs]
    assert names1[:8] == [f"{p}-ml{n}" for p in ("rp", "or") for n in (1, 2, 4, 8)]
    assert {"random", "q-learning"} <= set(names1)
    names3 = [c.name for c in t3.configs]
    assert names3[:4] == ["monolithic", "holistic-switch", "modular-switch-short",
                          "modular-switch-long"]
    long = t3.configs[3]
    assert long.learning_cycles == 15000 and [p.learn for p in long.phases[:3]] == [
        ("play",), ("hide",), ("switch",)]


@pytest.mark.parametrize("profile", ["paper", "tuned"])
def test_learning_happens_on_the_playing_task(profile: str) -> None:
    """CI's reduced Table 1: 3 runs of 1000 learning + 1000 test cycles; R&P with ML=1 must be
    above the random controller by 0.15 under both profiles (3 runs vary a lot: single runs
    range from 0.5 to 1.0, docs/experiments.md).  Judged by the `approach` RP-play: under
    the whole-cycle judge (the world's default) random moves already score about 0.7."""
    experiment = resolve("table1", profile)
    experiment = dataclasses.replace(experiment, configs=tuple(
        dataclasses.replace(c, world={**c.world, "play_judge": "approach"})
        for c in experiment.configs if c.name in ("rp-ml1", "random")))
    results = run_experiment(experiment, runs=3, jobs=1)
    p = {name: sum(float(r.P["global"] or 0.0) for r in results if r.config == name) / 3
         for name in ("rp-ml1", "random")}
    assert p["rp-ml1"] > p["random"] + 0.15, p


def test_profiles_differ_only_where_documented() -> None:
    """The paper profile has no covering, settling, trained bit or episodic predator; the
    tuned profile's overlays turn them on, and the paper profile refuses them outright."""
    paper, tuned = resolve("table3", "paper"), resolve("table3", "tuned")
    for config in paper.configs:
        assert all(p.settle == 0 and not p.signal and p.predator != "episodic"
                   for p in config.phases)
        assert not any(params.cover for params in params_of(config).values())
    hide = {c.name: c for c in tuned.configs}["modular-switch-long"].phases[1]
    assert (hide.signal, hide.predator, hide.episode, hide.settle) == (True, "episodic", 30, 500)
    assert params_of(tuned.configs[0])["switch"].b2 == 0.75
    text = ("name: x\nconfigs:\n  - {name: a, architecture: monolithic, phases: "
            "[{name: l, cycles: 5, learn: [global], settle: 1}, {name: t, cycles: 5, "
            "test: true}]}\n")
    with pytest.raises(ConfigError, match="settle is not in the paper profile"):
        parse_experiment(text)
    assert parse_experiment(text, profile="tuned").configs[0].phases[0].settle == 1


def test_fallback_moves_are_counted_per_cs_and_phase() -> None:
    """A run reports, per phase and CS, the cycles in control and the fallback moves."""
    config = scaled(resolve("table3"), 0.02).configs[2]  # modular-switch-short
    result = run_one(config, 0, 7)
    assert set(result.control) == {p.name for p in config.phases}
    assert set(result.control["train-play"]) == {"play"}
    test = result.control["test"]
    assert test["switch"]["cycles"] == config.phases[-1].cycles
    assert sum(test[cs]["cycles"] for cs in ("play", "hide") if cs in test) == \
        config.phases[-1].cycles
    assert all(0 <= c["fallback"] + c["standby"] <= c["cycles"] for c in test.values())


def test_runs_are_reproducible() -> None:
    config = scaled(resolve("table3"), 0.02).configs[1]  # holistic switch, 300 + 20 cycles
    a, b = run_one(config, 0, 7), run_one(config, 0, 7)
    assert a.P == b.P and a.population_sha256 == b.population_sha256
    assert set(a.population_sha256) == {"play", "hide", "switch"}


def test_cli_json_and_output_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["experiment", "table3", "--runs", "2", "--scale", "0.02", "--out",
                 str(tmp_path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["experiment"] == "table3" and doc["seconds"] > 0
    row = doc["results"][0]
    assert set(row) == {"config", "behaviour", "mean", "std", "runs"} and row["runs"] == 2
    assert {t["test"] for t in doc["tests"]} == {"kruskal", "mannwhitney"}
    assert set(doc["tests"][0]) == {"test", "a", "b", "behaviour", "p"}
    for name in ("report.md", "results.json", "runs.csv", "curves.csv", "learning_curves.png",
                 "box_global.png"):
        assert (tmp_path / name).stat().st_size > 0
    report = (tmp_path / "report.md").read_text()
    assert "Kruskal-Wallis" in report and "| Global | Global paper |" in report
    assert doc["run_info"] == {"engine": "in-process", "seed": 1, "jobs": 1, "scale": 0.02}


GOOD = """
name: mine
runs: 2
configs:
  - name: a
    architecture: play-cs
    phases:
      - {name: learn, cycles: 10, learn: [global], rp: play}
      - {name: test, cycles: 10, test: true, rp: play}
"""


@pytest.mark.parametrize("edit, message", [
    (("runs: 2", "rnus: 2"), "<yaml>:3: rnus: unknown key 'rnus'; did you mean 'runs'?"),
    (("runs: 2", "runs: two"), "runs: must be an integer, got 'two'"),
    (("architecture: play-cs", "architecture: play"),
     "configs[0].architecture: 'play' is not one of"),
    (("rp: play}", "rp: plya}"), "configs[0].phases[0].rp: 'plya' is not one of"),
    (("cycles: 10, learn", "cycles: -1, learn"), "phases[0].cycles: must be >= 1, got -1"),
    (("      - {name: test, cycles: 10, test: true, rp: play}\n", ""),
     "needs a test phase"),
    (("name: mine\n", ""), "missing required key 'name'"),
    (("rp: play}", "rp: play, signal: true}"),
     "configs[0].phases[0].signal: needs a basic CS as driver"),
    (("rp: play}", "rp: play, signal: 1}"), "phases[0].signal: must be true or false, got 1"),
    (("rp: play}", "rp: play, settle: 11}"), "phases[0].settle: must be at most cycles (10)"),
    (("test: true, rp: play}", "test: true, rp: play, settle: 5}"),
     "phases[1].settle: needs a learning phase"),
    (("rp: play}", "rp: play, driver: hide}"),
     "configs[0].phases[0]: driver 'hide' needs the switch architecture, not 'play-cs'"),
])
def test_bad_experiment_files_name_the_problem(edit: tuple[str, str], message: str) -> None:
    text = GOOD.replace(*edit)
    with pytest.raises(ConfigError) as err:
        parse_experiment(text, profile="tuned")  # settle and signal exist only there
    assert message in str(err.value)


def test_bad_cs_parameter_names_key_path() -> None:
    text = GOOD.replace("learn: [global], rp: play}", "learn: [global], rp: play}").replace(
        "    architecture: play-cs", "    architecture: play-cs\n    cs: {global: {bid_tax: 3}}")
    with pytest.raises(ConfigError, match=r"configs\[0\]\.cs\.global: .*bid_tax must be in"):
        parse_experiment(text)


@pytest.mark.parametrize("goal, claims, move_ok, verdict", [
    (True, True, True, True),      # hiding is the goal: claim control and hide well
    (True, True, False, False),    # claimed, but the move was wrong
    (True, False, True, False),    # a good move, but CS-switch was not told
    (False, False, False, True),   # not the goal: only the bit counts, and it says "not me"
    (False, True, True, False),    # claimed control when its behaviour is not wanted
])
def test_signal_verdict(goal: bool, claims: bool, move_ok: bool, verdict: bool) -> None:
    assert signal_verdict(move_ok, goal, claims) is verdict


SIGNAL = """
name: signal
profile: tuned
runs: 1
seed: 3
curve_bin: 1000
configs:
  - name: trained
    architecture: switch
    phases:
      - {name: train-hide, cycles: 2000, learn: [hide], driver: hide, rp: hide,
         predator: episodic, episode: 30, signal: true}
      - {name: check, cycles: 1000, driver: hide, rp: hide, predator: episodic, episode: 30,
         signal: true}
      - {name: test, cycles: 1, test: true}
"""


def test_cs_hide_learns_its_bit_to_cs_switch() -> None:
    """After a signal phase the frozen CS-hide's verdicts (bit right, and the move too while
    the predator is heard) are well above an untrained CS-hide's."""
    trained = parse_experiment(SIGNAL).configs[0]
    untrained = dataclasses.replace(trained, phases=trained.phases[1:])
    before = run_one(untrained, 0, 3, curve_bin=1000).curve
    after = run_one(trained, 0, 3, curve_bin=1000).curve
    assert after[-1] >= before[-1] + 0.25, (before, after)


@pytest.mark.slow
def test_table1_full() -> None:
    """Table 1 as the paper ran it (20 runs, 1000 + 1000 cycles), tuned profile.  Thresholds:
    the paper's R&P ML=1 value 0.904; R&P above only-rewards at every ML length.  (The paper
    profile misses both: docs/experiments.md, "What holds and what does not".)"""
    from alecsys_net.experiments.report import summary

    experiment = resolve("table1", "tuned")
    results = run_experiment(experiment, jobs=2)
    means = {r["config"]: r["mean"] for r in summary(experiment, results)
             if r["behaviour"] == "global"}
    assert means["rp-ml1"] >= 0.904
    for n in (1, 2, 4, 8):
        assert means[f"rp-ml{n}"] > means[f"or-ml{n}"]
