"""`marl-nav compare`: Table 1, every planner on maps A-D, with intervals and the paper's numbers.

```
marl-nav compare                          # dqn, dwa, astar, oracle on A-D, 1000 episodes per cell
marl-nav compare --episodes 10            # the paper's protocol (10 episodes per cell)
marl-nav compare --policy random --scenarios A,B --out results/compare
marl-nav compare --suite unseen            # the unseen-map suite: hand-made maps + the generated set
```

Writes `table1.json` (summaries and per-episode outcomes) and `table1.csv` to --out and prints
the table; with `--suite unseen`, `unseen.json` and `unseen.csv` (one row per hand-made map and
the row `generated`, see `marl_nav.evaluation.suites`). The options shared with `stress` and
`reproduce` are defined here.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from marl_nav.commands.world import add_world_arguments, world_overrides

DEFAULT_PLANNERS = ("dqn", "dwa", "astar", "oracle")
DEFAULT_SCENARIOS = ("A", "B", "C", "D")


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "compare",
        help="Table 1: planners on maps A-D with 95%% intervals, beside the paper's numbers",
        description="Evaluate planners on maps A-D on the frozen test seeds and print Table 1 "
        "(success, collision and timeout rates with Wilson 95%% intervals, mean steps with bootstrap "
        "intervals, the oracle ratio, clearance and planning time) beside the paper's numbers.",
    )
    p.add_argument(
        "--scenarios",
        default=None,
        help="comma-separated maps: shipped names or .toml paths (default A,B,C,D)",
    )
    p.add_argument(
        "--suite",
        default=None,
        metavar="NAME",
        help="evaluate a named suite instead of --scenarios: unseen (the maps of scenarios/unseen/ and the "
        "generated set, docs/evaluation.md)",
    )
    p.add_argument("--speed", type=int, default=1, help="obstacle speed k, sub-moves per robot step (default 1)")
    add_eval_arguments(p, default_out="results/compare")
    p.set_defaults(func=run)


def add_eval_arguments(
    p: argparse.ArgumentParser, default_out: str, default_planners: tuple[str, ...] = DEFAULT_PLANNERS
) -> None:
    """Options of every evaluating command: planners, episodes, workers, output folder."""
    p.add_argument(
        "--planners",
        default=",".join(default_planners),
        help=f"comma-separated planners to evaluate (default {','.join(default_planners)}); see marl_nav.policies.registry",
    )
    p.add_argument(
        "--policy",
        action="append",
        default=[],
        metavar="NAME",
        help="add a planner to --planners (repeatable, e.g. --policy random)",
    )
    p.add_argument(
        "--planner-arg",
        action="append",
        default=[],
        metavar="PLANNER:KEY=VALUE",
        help="keyword argument for one planner's factory, e.g. dwa:horizon=3 (repeatable)",
    )
    p.add_argument(
        "--checkpoint", default=None, metavar="PATH", help="dqn checkpoint (default: the shipped paper-s0 one)"
    )
    p.add_argument(
        "--episodes", type=int, default=1000, help="episodes per cell (default 1000; 10 is the paper's protocol)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="worker processes (default: one per core, at most 2, for 4000+ episodes; 1: in-process)",
    )
    from marl_nav.commands.simulate import add_obstacle_policy_argument

    add_obstacle_policy_argument(p)
    p.add_argument("--out", default=default_out, help=f"output folder (default {default_out})")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_world_arguments(p)


def scenario_overrides(args) -> dict:
    """Scenario fields every evaluated map gets from the command line (the world flags and
    --obstacle-policy given)."""
    overrides = world_overrides(args)
    if getattr(args, "obstacle_policy", None):
        overrides["obstacle_policy"] = args.obstacle_policy
    return overrides


def planners_from_args(args) -> list[str]:
    """--planners plus every --policy, without repeats, checked against the registry."""
    from marl_nav.evaluation import check_planners

    names = [n.strip() for n in args.planners.split(",") if n.strip()]
    for item in args.policy:
        names += [n.strip() for n in item.split(",") if n.strip()]
    names = list(dict.fromkeys(names))
    if not names:
        raise ValueError("--planners: give at least one planner")
    check_planners(names)
    return names


def planner_kwargs_from_args(args, planners: list[str]) -> dict[str, dict]:
    """Per-planner factory options from --planner-arg and --checkpoint."""
    from marl_nav.commands.simulate import parse_policy_args

    kwargs: dict[str, dict] = {}
    for item in args.planner_arg:
        name, sep, rest = item.partition(":")
        if not sep or name not in planners:
            raise ValueError(
                f"--planner-arg {item!r}: must be PLANNER:KEY=VALUE with PLANNER one of {', '.join(planners)}"
            )
        kwargs.setdefault(name, {}).update(parse_policy_args([rest]))
    if args.checkpoint is not None:
        if not Path(args.checkpoint).exists():
            raise FileNotFoundError(f"--checkpoint {args.checkpoint}: no such file or folder")
        kwargs.setdefault("dqn", {})["checkpoint"] = str(args.checkpoint)
    from marl_nav.policies.registry import make_planner

    for name in planners:  # a wrong keyword or a missing checkpoint fails here, in one line, before any work
        make_planner(name, **kwargs.get(name, {}))
    return kwargs


def check_eval_args(args) -> None:
    if args.episodes < 1:
        raise ValueError(f"--episodes: must be >= 1, got {args.episodes}")
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")


def split_names(text: str, option: str) -> list[str]:
    names = [n.strip() for n in text.split(",") if n.strip()]
    if not names:
        raise ValueError(f"{option}: give at least one name")
    return names


def command_line(args) -> str:
    """The command as typed, when this process runs it from the shell; else its name."""
    argv = sys.argv[1:]
    return "marl-nav " + " ".join(argv) if argv[:1] == [args.command] else f"marl-nav {args.command}"


def meta_of(args, **extra) -> dict:
    """The settings recorded beside results."""
    from marl_nav.evaluation import EVAL_SEED_BASE

    return {
        "command": command_line(args),
        "episodes per cell": args.episodes,
        "test seeds": f"{EVAL_SEED_BASE}..{EVAL_SEED_BASE + args.episodes - 1}",
        **extra,
    }


def run(args) -> int:
    from marl_nav.evaluation import UNSEEN_SEED_BASE, cell_specs, evaluate, summarize_all, write_results
    from marl_nav.evaluation.suites import suite_specs
    from marl_nav.report import table1
    from marl_nav.scenario import load_scenario

    check_eval_args(args)
    if args.suite is not None and args.scenarios is not None:
        raise ValueError("--suite and --scenarios: give one (a suite names its own maps)")
    planners = planners_from_args(args)
    kwargs = planner_kwargs_from_args(args, planners)
    overrides = scenario_overrides(args)
    extra = {}
    if args.suite is not None:
        specs = suite_specs(args.suite, planners, args.episodes, [args.speed], kwargs, overrides)
        last = UNSEEN_SEED_BASE + args.episodes - 1
        extra = {"suite": args.suite, "generated set seeds": f"{UNSEEN_SEED_BASE}..{last} (one layout each)"}
    else:
        names = split_names(args.scenarios or ",".join(DEFAULT_SCENARIOS), "--scenarios")
        specs = cell_specs([load_scenario(s) for s in names], planners, [args.speed], kwargs, overrides=overrides)
    cells = evaluate(specs, episodes=args.episodes, workers=args.workers, progress=not args.quiet, desc="compare")
    summaries = summarize_all(cells)
    meta = meta_of(args, planners=",".join(planners), speed=args.speed, planner_args=kwargs, **extra, **overrides)
    files = write_results(args.out, args.suite or "table1", summaries, cells, meta)
    print(table1(summaries, paper=args.suite is None))
    if args.suite is None:
        print("paper: 10 episodes per cell; ours: Wilson / bootstrap 95% intervals in brackets")
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
