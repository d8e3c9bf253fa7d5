"""`alecsys gym ENV_ID`: an ALECSYS classifier system on a Gymnasium task, beside random and
tabular Q-learning (docs/gym.md)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from alecsys_net.cli.engine_args import add_engine_arguments, coordinator_slice, engine_text
from alecsys_net.edge.argtypes import finite_float
from alecsys_net.errors import CliError


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "gym", help="learn a Gymnasium task (Discrete/MultiBinary in, Discrete out)",
        description="Train an ALECSYS classifier system (and the peers) on a Gymnasium "
                    "environment, then test each greedy copy.  Example: alecsys gym "
                    "FrozenLake-v1 --env-kwarg is_slippery=false --json")
    p.add_argument("env_id", metavar="ENV_ID",
                   help="a Gymnasium id, e.g. FrozenLake-v1 or "
                        "alecsys_net.world:alecsys/AutoNoMouse-v0")
    p.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                   help="keyword for gymnasium.make (VALUE is read as YAML); repeatable")
    p.add_argument("--episodes", type=int, default=1000, help="training episodes per run")
    p.add_argument("--eval-episodes", type=int, default=100,
                   help="greedy test episodes per run (a second environment, seeded apart)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="truncate every episode after this many steps")
    p.add_argument("--seed", type=int, default=1, help="first seed")
    p.add_argument("--runs", type=int, default=1,
                   help="independent runs on seeds SEED, SEED+1, ... (figures are their mean)")
    p.add_argument("--agents", default="cs,random,q-learning",
                   help="comma-separated: cs, random, q-learning")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="an ICS parameter (see alecsys_net/ics/params.py); repeatable")
    p.add_argument("--reward-scale", type=finite_float, default=10.0,
                   help="reinforcement = scale x reward")
    p.add_argument("--punishment", type=finite_float, default=10.0,
                   help="subtracted from the reinforcement where --punish says")
    p.add_argument("--punish", choices=("never", "nonpositive", "failure"), default="failure",
                   help="failure: an episode that terminates without a positive reward; "
                        "nonpositive: every step whose reward is <= 0")
    p.add_argument("--q-param", action="append", default=[], metavar="KEY=VALUE",
                   help="Q-learning peer: alpha, gamma or epsilon; repeatable")
    add_engine_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from alecsys_net.experiments.gym_agent import GymRun, QOptions, Reinforcement, compare

    for name in ("episodes", "eval_episodes"):
        if getattr(args, name) < 0:
            raise CliError(f"--{name.replace('_', '-')} must be >= 0, got {getattr(args, name)}")
    if args.runs < 1:
        raise CliError(f"--runs must be at least 1, got {args.runs}")
    gym_run = GymRun(
        args.env_id, pairs(args.env_kwarg, "--env-kwarg"), args.episodes, args.eval_episodes,
        args.seed, args.max_steps, pairs(args.param, "--param"),
        Reinforcement(args.reward_scale, args.punishment, args.punish),
        QOptions.from_mapping(pairs(args.q_param, "--q-param"), "--q-param"))
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    engine = engine_for(args)
    result = compare(gym_run, engine, agents, args.runs,
                     on_run=None if args.json else _print_run)
    result["engine"] = engine_text(engine)
    if args.json:
        print(json.dumps(result))
    else:
        _print_table(result)
    return 0


def engine_for(args: argparse.Namespace) -> Any:
    from alecsys_net.fleet.engine_spec import EngineSpec

    if args.workers is None:
        if args.partitions < 1:
            raise CliError(f"--partitions must be at least 1, got {args.partitions}")
        return EngineSpec("inprocess", args.partitions)
    if args.workers < 1:
        raise CliError(f"--workers must be at least 1, got {args.workers}")
    from alecsys_net.workers.local import zenoh_engine

    return zenoh_engine(args.workers, args.topology, coordinator_slice(args))


def pairs(items: list[str], option: str) -> dict[str, Any]:
    """KEY=VALUE strings as a mapping, each VALUE read as YAML (true, 0.5, [1, 2], text)."""
    import yaml

    out: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"{option} wants KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = yaml.safe_load(text)
        except yaml.YAMLError as err:
            raise CliError(f"{option} {key.strip()}: cannot read {text!r} "
                           f"({type(err).__name__})") from err
    return out


def _print_run(one: dict[str, Any]) -> None:
    print(f"{one['agent']:>10} seed {one['seed']}: greedy success "
          f"{one['greedy']['success_rate']:.2f}, return {one['greedy']['mean_return']:.3f} "
          f"({one['seconds']:.1f} s)", file=sys.stderr)


def _print_table(result: dict[str, Any]) -> None:
    print(f"{result['env_id']} {result['env_kwargs'] or ''}: {result['episodes']} training "
          f"episodes, {result['eval_episodes']} greedy test episodes, seeds "
          f"{result['seeds'][0]}..{result['seeds'][-1]}, engine {result['engine']}")
    print(f"{'agent':>10}  {'success':>7}  {'return':>8}  {'rewarded steps':>14}  {'seconds':>7}")
    for name, a in result["agents"].items():
        print(f"{name:>10}  {a['greedy_success_rate']:7.3f}  {a['greedy_mean_return']:8.3f}  "
              f"{a['greedy_rewarded_step_fraction']:14.3f}  {a['seconds']:7.1f}")
