"""The paper's findings, checked against an experiment's results (report.md's last table).

Each built-in table of the paper comes with the claims a reproduction must show (section 5):
R&P beats only-rewards, ML=1 is the best length, the speed remark of 4.3, the ranking of the
architectures in Table 3.  A claim that does not hold is printed with the figure and the
traced cause, so a reader of report.md never has to guess why (docs/experiments.md has the
traces).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from alecsys_net.experiments.runner import RunResult

Values = Callable[[str], list[float]]
"""Global P of a configuration's runs."""

WHY = {
    "paper": ("Table 1's and the speed experiment's runs split between about 0.99 and the "
              "floors: in a failing run one general rule that goes straight on, right every "
              "time with the light ahead, also holds a side situation where it is right "
              "56-65% of the time, above the +10/-15 break-even of 60%, so the side "
              "situation's specific rules never outbid it; in Table 3 CS-switch ends up "
              "handing control to one basic CS whatever its 2-bit input says: under modular "
              "shaping nothing ever trains the basic CSs' bits, so the input tells the "
              "predator's presence only by accident (a traced run chose CS-play in every test "
              "cycle), and under holistic shaping CS-switch also hands the predator-free "
              "cycles to CS-hide, whose standing still there RP-play rewards about two thirds "
              "of the time (the light's own move seldom takes it a whole step away), above "
              "the break-even, so nothing punishes that choice off (docs/experiments.md, "
              "\"Table 1's play-cs\" and \"The paper profile's populations and life tax\")"),
    "tuned": ("holistic-switch's runs split between 0.93-0.99 and much lower ones, so its "
              "mean stays below monolithic's; modular shaping loses hiding points where "
              "CS-switch hands over control (docs/experiments.md, \"Ablations of the tuned "
              "profile\" and \"For the next engineer\")"),
}
"""The traced cause of a profile's misses, printed under the table when a claim misses."""


@dataclass(frozen=True, slots=True)
class Finding:
    claim: str
    measured: str
    holds: bool
    answered: bool = False
    """A question the paper asks rather than a target (Table 2): answered, either way."""


def _mean(x: list[float]) -> float:
    return float(np.mean(x)) if x else float("nan")


def _p(x: list[float], y: list[float], alternative: str = "two-sided") -> float:
    if len(x) < 2 or len(y) < 2 or np.ptp(x + y) == 0:
        return 1.0
    return float(stats.mannwhitneyu(x, y, alternative=alternative).pvalue)


def table1(P: Values) -> list[Finding]:
    lengths = (1, 2, 4, 8)
    ps = [_p(P(f"rp-ml{m}"), P(f"or-ml{m}"), "greater") for m in lengths]
    beats = all(p < 0.05 for p in ps)
    ml1, ml8 = P("rp-ml1"), P("rp-ml8")
    p18 = _p(ml1, ml8)
    better = "ML=1" if _mean(ml1) > _mean(ml8) else "ML=8"
    return [
        Finding("R&P beats only-rewards at every ML length (one-sided Mann-Whitney p < 0.05)",
                "p = " + ", ".join(f"{p:.2g}" for p in ps), beats),
        Finding("R&P ML=1 >= 0.90", f"{_mean(ml1):.3f}", _mean(ml1) >= 0.90),
        Finding("Table 2: does ML=1 beat ML=8 (R&P)?",
                f"{better} higher, p = {p18:.2g}", p18 < 0.05 and better == "ML=1",
                answered=True),
    ]


def speed(P: Values) -> list[Finding]:
    s1, s2, s4 = P("speed-1"), P("speed-2"), P("speed-4")
    gap = _mean(s2) - _mean(s1)
    p12, p42 = _p(s2, s1, "greater"), _p(s4, s2, "greater")
    return [
        Finding("speed 1 at least 0.15 below speed 2 (p < 0.01)",
                f"{_mean(s1):.3f} vs {_mean(s2):.3f}, p = {p12:.2g}", gap >= 0.15 and p12 < 0.01),
        Finding("speed 4 above speed 2", f"{_mean(s4):.3f} vs {_mean(s2):.3f}, p = {p42:.2g}",
                _mean(s4) > _mean(s2)),
    ]


def table3(P: Values, fallback_max: float) -> list[Finding]:
    mono, hol = P("monolithic"), P("holistic-switch")
    short, long_ = P("modular-switch-short"), P("modular-switch-long")
    groups = [g for g in (mono, hol, short, long_) if len(g) >= 2]
    pooled = [v for g in groups for v in g]
    kw = float(stats.kruskal(*groups).pvalue) if len(groups) > 1 and np.ptp(pooled) else 1.0
    m = {name: _mean(g) for name, g in (("mono", mono), ("hol", hol), ("short", short),
                                        ("long", long_))}
    return [
        Finding("holistic-switch >= 0.85 and above monolithic",
                f"{m['hol']:.3f} vs {m['mono']:.3f}", m["hol"] >= 0.85 and m["hol"] > m["mono"]),
        Finding("modular-switch-long >= holistic-switch", f"{m['long']:.3f} vs {m['hol']:.3f}",
                m["long"] >= m["hol"]),
        Finding("modular-switch-short >= monolithic", f"{m['short']:.3f} vs {m['mono']:.3f}",
                m["short"] >= m["mono"]),
        Finding("modular-switch-long >= 0.95", f"{m['long']:.3f}", m["long"] >= 0.95),
        Finding("Kruskal-Wallis over the four architectures p < 1e-4", f"p = {kw:.2g}",
                kw < 1e-4),
        Finding("no classifier system above a 5% fallback-move rate in the test (mean)",
                f"largest {fallback_max:.3f}", fallback_max <= 0.05),
    ]


def check(experiment: str, results: list[RunResult],
          fallback_means: list[float]) -> list[Finding]:
    """The findings of a built-in experiment (none for other experiments)."""
    def P(config: str) -> list[float]:
        return [float(v) for r in results if r.config == config
                if (v := r.P.get("global")) is not None]
    if experiment == "table1":
        return table1(P)
    if experiment == "speed":
        return speed(P)
    if experiment == "table3":
        return table3(P, max(fallback_means, default=0.0))
    return []


def markdown(findings: list[Finding], profile: str) -> list[str]:
    """The section of report.md: every claim, what was measured, and why it missed."""
    if not findings:
        return []
    lines = ["## The paper's findings, checked", "",
             "| the paper's finding | measured | holds? |", "|---|---|---|"]
    for f in findings:
        verdict = "answered" if f.answered else ("yes" if f.holds else "**no**")
        lines.append(f"| {f.claim} | {f.measured} | {verdict} |")
    if any(not f.holds and not f.answered for f in findings):
        lines += ["", f"Why the misses: {WHY.get(profile, WHY['paper'])}."]
    return [*lines, ""]
