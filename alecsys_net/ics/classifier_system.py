"""The coordinator of one classifier system: MLprocess, EFprocess and GAprocess (Fig. 2, 4).

It owns the message list, runs the auction over the partitions' merged candidates, resolves
effector conflicts, computes bucket-brigade payments and reinforcement, watches the energy for
a steady state and plans GA rounds.  Partitions are reached through a `Backend`: in one process
(`inprocess.InProcessBackend`) or over Zenoh (the distributed engine); the semantics are the
same, so the runs are identical.

Timing (one down-up round trip per cycle): the broadcast of cycle t carries ML(t) and the credit
of cycle t-1; partitions apply the credit, report their statistics, match ML(t) and answer with
their top-L candidates.  A GA round, when the detector fires at the end of cycle t, first asks
for nominations (applying credit(t)), then its children travel with the broadcast of t+1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from alecsys_net.ics.exchange import (
    NO_CHILDREN,
    NO_POSTER,
    Candidates,
    Children,
    ChildSpec,
    Credit,
    CycleDown,
    CycleUp,
    NominateRequest,
    Nominations,
    SliceStats,
    Weakest,
    is_standby,
)
from alecsys_net.ics.genetic import cover_rule, plan_children
from alecsys_net.ics.learning import BackendLoad, CSStats
from alecsys_net.ics.params import ICSParams
from alecsys_net.ics.population import Population, from_fixed_point
from alecsys_net.ics.steady_state import SteadyStateDetector

__all__ = ["Backend", "ClassifierSystem", "CoordinatorState", "Decision"]

TAG_DETECTOR = 0b00
TAG_INTERNAL = 0b01
TAG_CAUSED_ACTION = 0b10


class Backend(Protocol):
    """Where the partitions live; every call returns the merged answer of all of them."""

    def cycle(self, down: CycleDown) -> CycleUp: ...

    def nominate(self, request: NominateRequest) -> Nominations: ...

    def population(self) -> Population: ...

    def load(self) -> BackendLoad:
        """Where the cycle time went so far (an empty load without worker processes)."""

    def close(self) -> None: ...


@dataclass(slots=True)
class Decision:
    """The outcome of one cycle's auction."""

    action: int | None
    """The applied motor message's effector bits, or None when no motor message won."""
    winners: Candidates
    motor: list[bool]
    survived: list[bool]
    """Motor winners agreeing with the applied action, and every non-motor winner."""
    caused: list[bool]
    standby: bool = False
    """The applied motor message came from an inactive rule standing in: no active rule of
    this classifier system proposed a move in this situation."""


@dataclass
class CoordinatorState:
    """Everything the coordinator must keep to continue a run exactly (checkpointable)."""

    cycle: int = 0
    next_gid: int = 0
    carried: list[tuple[int, int]] = field(default_factory=list)
    """(message, poster gid) posted by last cycle's winners, best first."""
    pending_credit: Credit | None = None
    pending_children: Children = NO_CHILDREN
    energy_history: list[int] = field(default_factory=list)
    """The detector's window; filled in by `ClassifierSystem.snapshot()`."""
    ga_rounds: int = 0
    mutespec_rounds: int = 0
    cover_rounds: int = 0
    last_ga_cycle: int = -1


class ClassifierSystem:
    """One ICS driven cycle by cycle: `decide(detector messages)`, then `reinforce(r)`
    (a `learning.LearningCS`)."""

    def __init__(self, params: ICSParams, seed: int, backend: Backend,
                 state: CoordinatorState | None = None) -> None:
        self.params = params
        self.seed = seed
        self.backend = backend
        self.state = state or CoordinatorState(next_gid=params.population)
        self.frozen = False
        self.discovery = True
        """False: no GA, mutespec or covering; credit assignment goes on, so strengths settle
        on the rules there are (the end of a learning phase, before a freeze)."""
        self.detector = SteadyStateDetector(params.steady_window)
        self.detector.history.extend(self.state.energy_history)
        self.slice_stats = SliceStats(0, 0, 0)
        """The partitions' merged statistics of the last cycle (energy, active rules)."""
        self._ml_posters: list[int] = []
        self._previous_winners: list[int] = []
        self._detector: tuple[int, ...] = ()
        self._decision: Decision | None = None
        self._weakest: Weakest | None = None
        """The partitions' merged `CycleUp.weakest` of this cycle (covering without a round
        trip)."""
        tag_shift = params.k - params.tag_bits
        self._tag_mask = ((1 << params.tag_bits) - 1) << tag_shift
        self._tag_shift = tag_shift
        self._effector_mask = (1 << params.effector_bits) - 1
        self._params_without_mutespec = params.replace(mutespec=False)

    # -- the cycle -------------------------------------------------------------------------
    def decide(self, detector_messages: Sequence[int]) -> Decision:
        """Steps 1-4 and 7 of section 3.2.1: broadcast ML, gather, auction, effector."""
        st = self.state
        room = max(0, self.params.message_list - len(detector_messages))
        internal = st.carried[:room]
        messages = tuple(int(m) for m in detector_messages) + tuple(m for m, _ in internal)
        self._ml_posters = [NO_POSTER] * len(detector_messages) + [g for _, g in internal]
        self._previous_winners = sorted({g for _, g in st.carried})
        down = CycleDown(st.cycle, messages, st.pending_credit, st.pending_children)
        st.pending_credit, st.pending_children = None, NO_CHILDREN
        up = self.backend.cycle(down)
        self._weakest = up.weakest
        self._observe(up.stats)
        self._decision = self._effector(up.candidates)
        self._detector = tuple(int(m) for m in detector_messages)
        return self._decision

    def reinforce(self, reward: float) -> None:
        """Steps 5-9: payments, reinforcement, taxes (as credit), then maybe a GA round."""
        decision = self._decision
        if decision is None:
            raise RuntimeError("reinforce() called without decide()")
        self._decision = None
        st = self.state
        st.carried = self._post(decision)
        if not self.frozen:
            credit = self._credit(decision, reward)
            ga_due = self.discovery and self._ga_due()
            cover = (self.discovery and self.params.cover and decision.action is None
                     and bool(self._detector))
            if cover and not ga_due and self._weakest is not None and not credit.gid:
                self._cover(credit, self._weakest)
            elif ga_due or cover:
                self._ga_round(credit, ga_due, self._detector[0] if cover else None)
            else:
                st.pending_credit = credit
        st.cycle += 1

    def end_episode(self) -> None:
        """The task started over: drop the internal messages posted so far, so that the next
        cycle's winners pay nobody (with the implicit bucket brigade) and match no message of
        the last episode.  Call it after `reinforce()` of the episode's last step."""
        if self._decision is not None:
            raise RuntimeError("end_episode() called between decide() and reinforce()")
        self.state.carried = []

    # -- EFprocess -------------------------------------------------------------------------
    def _effector(self, winners: Candidates) -> Decision:
        """Apply the best motor message; conflicting motor messages are discarded."""
        if self.params.tag_bits and self.params.motor_tag:
            top_bit = self.params.k - 1
            motor = [(c.action >> top_bit) & 1 == 1 for c in winners]
        else:
            motor = [True] * len(winners)
        mask = self._effector_mask
        applied = next((c.action & mask for c, m in zip(winners, motor, strict=True) if m), None)
        survived = [not m or (c.action & mask) == applied
                    for c, m in zip(winners, motor, strict=True)]
        caused = [m and s for m, s in zip(motor, survived, strict=True)]
        standby = any(c and is_standby(w) for c, w in zip(caused, winners, strict=True))
        return Decision(applied, winners, motor, survived, caused, standby)

    def _post(self, d: Decision) -> list[tuple[int, int]]:
        """Surviving winners post their actions, re-tagged, as next cycle's internal messages."""
        out = []
        for c, survived, caused in zip(d.winners, d.survived, d.caused, strict=True):
            if not survived:
                continue
            action = c.action
            if self.params.tag_bits:
                tag = TAG_CAUSED_ACTION if caused else TAG_INTERNAL
                action = (action & ~self._tag_mask) | (tag << self._tag_shift)
            out.append((action, c.gid))
        return out

    def _credit(self, d: Decision, reward: float) -> Credit:
        """Bucket brigade: each surviving winner pays its bid to the posters of the messages
        that matched its conditions (implicit: to last cycle's surviving winners); the winners
        that caused the action share the reward."""
        deltas: dict[int, float] = {}
        winner_gids: set[int] = set()
        n_causers = sum(d.caused)
        share = reward / n_causers if n_causers else 0.0
        posters_of = self._ml_posters
        for c, survived, caused in zip(d.winners, d.survived, d.caused, strict=True):
            if not survived:
                continue
            winner_gids.add(c.gid)
            deltas[c.gid] = deltas.get(c.gid, 0.0) - c.bid + (share if caused else 0.0)
            if self.params.implicit_bucket_brigade:
                posters = self._previous_winners
            else:
                posters = sorted({posters_of[j] for j in range(len(posters_of))
                                  if (c.matched >> j) & 1 and posters_of[j] != NO_POSTER})
            for poster in posters:
                deltas[poster] = deltas.get(poster, 0.0) + c.bid / len(posters)
        order = sorted(deltas)
        return Credit(self.state.cycle, order, [deltas[g] for g in order],
                      [g in winner_gids for g in order])

    # -- GAprocess -------------------------------------------------------------------------
    def _observe(self, stats: SliceStats) -> None:
        self.slice_stats = stats
        self._steady = self.detector.observe(stats.energy_fx)

    def _ga_due(self) -> bool:
        p, st = self.params, self.state
        if not (p.ga or p.mutespec) or not self._steady:
            return False
        return st.last_ga_cycle < 0 or st.cycle - st.last_ga_cycle >= p.min_ga_interval

    def _ga_round(self, credit: Credit, ga: bool, cover_message: int | None) -> None:
        """GA steps 1-4 (and mutespec) when due, and covering when nothing could act: one
        nomination round trip; the children travel with the next broadcast."""
        p, st = self.params, self.state
        n_children = p.children_per_ga if ga and p.ga else 0
        n_cover = 0 if cover_message is None else 1
        request = NominateRequest(st.cycle, credit, n_children, n_children + 2 + n_cover,
                                  ga and p.mutespec)
        nominations = self.backend.nominate(request)
        if not n_children:
            nominations = nominations._replace(parent_gid=nominations.parent_gid[:0])
        children = plan_children(nominations, p if ga else self._params_without_mutespec,
                                 self.seed, st.cycle, st.next_gid)
        if cover_message is not None:
            taken = set(children.position_gid.tolist())
            position = next(g for g in nominations.weak_gid.tolist() if g not in taken)
            cover = self._cover_child(cover_message, position, st.next_gid + children.size)
            children = Children.concat([children, Children.of([cover])])
        st.next_gid += children.size
        st.pending_children = children
        if ga:
            st.ga_rounds += 1
            st.mutespec_rounds += bool((children.mutespec_position >= 0).any())
            st.last_ga_cycle = st.cycle
            self.detector.restart()

    def _cover(self, credit: Credit, weakest: Weakest) -> None:
        """A covering round without its round trip: every partition matched nothing and sent
        its weakest rule after this cycle's taxes, which is what the nomination would have
        found; the credit goes with the next broadcast, before the child, as it would have
        been applied in the nomination round."""
        st = self.state
        st.pending_credit = credit
        st.pending_children = Children.of([self._cover_child(self._detector[0], weakest.gid,
                                                             st.next_gid)])
        st.next_gid += 1

    def _cover_child(self, message: int, position: int, gid: int) -> ChildSpec:
        """Covering: a rule matching ``message`` replaces the rule at ``position``."""
        p, st = self.params, self.state
        rule = cover_rule(message, p, self.seed, st.cycle, gid)
        st.cover_rounds += 1
        return ChildSpec(position, gid, rule, rule, 0, False, False, p.initial_strength, -1, 0)

    # -- views -----------------------------------------------------------------------------
    @property
    def energy(self) -> float:
        return from_fixed_point(self.slice_stats.energy_fx)

    def snapshot(self) -> CoordinatorState:
        """The coordinator's state, complete, after a flush (for checkpoints)."""
        self.flush()
        self.state.energy_history = list(self.detector.history)
        return self.state

    def flush(self) -> None:
        """Apply pending credit and GA children now (before gathering or saving); the run
        continues exactly as if it had not been flushed."""
        st = self.state
        if st.pending_credit is not None or st.pending_children.size:
            self.backend.cycle(CycleDown(st.cycle, (), st.pending_credit, st.pending_children))
            st.pending_credit, st.pending_children = None, NO_CHILDREN

    def population(self, flush: bool = True) -> Population:
        """The whole population, gathered after a flush; ``flush=False`` gathers it as the
        partitions hold it now (the last cycle's pending credit not yet applied): a read that
        sends the partitions nothing but the gather, for observers such as telemetry."""
        if flush:
            self.flush()
        return self.backend.population()

    def stats(self) -> CSStats:
        """Its figures for telemetry (no request to the partitions)."""
        st = self.state
        return CSStats(st.cycle, self.energy, st.ga_rounds, st.mutespec_rounds,
                       st.cover_rounds, self.frozen, True, self.backend.load())

    def close(self) -> None:
        """Release the backend (stop its workers); idempotent."""
        self.backend.close()
