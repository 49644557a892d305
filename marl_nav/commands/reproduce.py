"""`marl-nav reproduce`: the paper's Tables 1 and 2 and Figs. 5 and 6, the unseen suite as Table 3,
in one folder with a report.

```
marl-nav reproduce                       # shipped checkpoints, 1000 episodes per cell
marl-nav reproduce --episodes 10         # the paper's protocol, a few seconds
marl-nav reproduce --train               # train the DQN first (paper protocol), then evaluate it
marl-nav reproduce --no-unseen           # Tables 1 and 2 only
```

Runs `compare` (maps A-D), `stress` (one map, speeds 1x..6x) and `compare --suite unseen`
(Table 3) for the shipped learned planners (dqn, and robust, ppo, ppo-nav, ppo-speed and imitate when their checkpoints are
shipped: `marl_nav.policies.registry.SHIPPED`), dwa, astar and oracle on the frozen test seeds,
in one pass over a pool of worker processes (a cell two tables share, the stress map at 1x, is
played once). A learned planner plays with its own observation layout and action set (its
`scenario_overrides`); the others with the maps' own settings. Renders the figures and writes
to --out: `report.md`, `table1.{json,csv}`, `table2.{json,csv}`, `table3.{json,csv}`,
`stress.png`, `environments.png`, `trajectories.png` and one GIF per planner.
"""

from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

from marl_nav.commands.compare import (
    DEFAULT_SCENARIOS,
    add_eval_arguments,
    check_eval_args,
    command_line,
    planner_kwargs_from_args,
    planners_from_args,
    scenario_overrides,
    split_names,
)
from marl_nav.commands.stress import DEFAULT_SCENARIO, DEFAULT_SPEEDS, parse_speeds

# Every planner of the reproduction, in table order; the learned ones only when shipped.
REPRODUCE_PLANNERS = ("dqn", "robust", "ppo", "ppo-nav", "ppo-speed", "imitate", "dwa", "astar", "oracle")


def default_planners() -> tuple[str, ...]:
    """`REPRODUCE_PLANNERS` that are registered and (learned ones) have their checkpoint shipped."""
    from marl_nav.policies.registry import shipped

    return tuple(name for name in REPRODUCE_PLANNERS if shipped(name))


def add_parser(subparsers) -> None:
    from marl_nav.evaluation import EVAL_SEED_BASE

    p = subparsers.add_parser(
        "reproduce",
        help="the whole reproduction: Tables 1 and 2, figures and report.md in one folder",
        description="Evaluate the shipped (or a freshly trained) DQN and the baselines for Table 1 (maps A-D) "
        "and Table 2 (obstacle speeds), render the figures and write report.md beside the JSON/CSV results.",
    )
    p.add_argument("--scenarios", default=",".join(DEFAULT_SCENARIOS), help="Table 1 maps (default A,B,C,D)")
    p.add_argument(
        "--stress-scenario", default=DEFAULT_SCENARIO, help=f"Table 2 map (default {DEFAULT_SCENARIO}; see stress)"
    )
    p.add_argument("--speeds", default=DEFAULT_SPEEDS, help=f"Table 2 obstacle speeds (default {DEFAULT_SPEEDS})")
    p.add_argument(
        "--seed", type=int, default=EVAL_SEED_BASE, help=f"episode seed of the figures (default {EVAL_SEED_BASE})"
    )
    p.add_argument("--train", action="store_true", help="train the DQN first (marl_nav.rl.train) and evaluate that")
    p.add_argument(
        "--train-episodes", type=int, default=None, help="with --train: training episodes (default: the paper's 3000)"
    )
    p.add_argument(
        "--unseen",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="Table 3: every planner on the unseen suite (hand-made maps and the generated set; default on)",
    )
    add_eval_arguments(p, default_out="results/reproduce", default_planners=default_planners())
    p.set_defaults(func=run)


def train_checkpoint(out: Path, episodes: int | None, world: dict | None = None) -> Path:
    """Train with the paper protocol (seed 0) into `out/train`, with the world flags given
    (`world_overrides`: actions, collision, diagonals); returns that run folder."""
    from marl_nav.rl.config import preset
    from marl_nav.rl.train import train

    config = preset("paper", **(world or {}), **({} if episodes is None else {"episodes": episodes}))
    train(config, out / "train")
    return out / "train"  # the dqn planner loads the selected best_model.pt from a run folder


def run(args) -> int:
    from tqdm.auto import tqdm

    from marl_nav.commands.render import environments_figure, episode_gif, trajectories_figure
    from marl_nav.commands.stress import stress_figure
    from marl_nav.evaluation import (
        EVAL_SEED_BASE,
        UNSEEN_SEED_BASE,
        auto_workers,
        build_planner,
        cell_specs,
        evaluate,
        make_pool,
        summarize_all,
        write_results,
    )
    from marl_nav.evaluation.cells import planner_scenario_overrides
    from marl_nav.evaluation.suites import suite_specs
    from marl_nav.policies.registry import SHIPPED
    from marl_nav.report import table1, table2, write_report
    from marl_nav.scenario import load_scenario

    started = time.perf_counter()
    check_eval_args(args)
    if args.train_episodes is not None and not args.train:
        raise ValueError("--train-episodes: only with --train")
    planners = planners_from_args(args)
    speeds = parse_speeds(args.speeds)
    scenarios = [load_scenario(s, **scenario_overrides(args)) for s in split_names(args.scenarios, "--scenarios")]
    stress_map = load_scenario(args.stress_scenario)
    out = Path(args.out)
    if args.train:
        if args.checkpoint is not None:
            raise ValueError("--train and --checkpoint: give one (--train writes its own checkpoint)")
        args.checkpoint = str(train_checkpoint(out, args.train_episodes, scenario_overrides(args)))
        print(f"trained: {args.checkpoint}")
    kwargs = planner_kwargs_from_args(args, planners)

    # one pass over every cell of both tables; a cell they share is played once
    specs1 = cell_specs(scenarios, planners, speeds=[1], planner_kwargs=kwargs, overrides=scenario_overrides(args))
    specs2 = cell_specs(
        [stress_map], planners, speeds=speeds, planner_kwargs=kwargs, overrides=scenario_overrides(args)
    )
    specs3 = (
        suite_specs("unseen", planners, args.episodes, [1], kwargs, scenario_overrides(args)) if args.unseen else []
    )
    unique = {s.key: s for s in [*specs1, *specs2, *specs3]}
    workers = args.workers or auto_workers(len(unique) * args.episodes)
    pool = make_pool(workers) if workers > 1 else None
    try:
        cells = evaluate(
            list(unique.values()),
            episodes=args.episodes,
            workers=workers,
            progress=not args.quiet,
            desc="reproduce: evaluate",
            pool=pool,
        )
    finally:
        if pool is not None:
            pool.shutdown()
    by_key = dict(zip(unique, cells, strict=True))
    cells1 = [by_key[s.key] for s in specs1]
    cells2 = [by_key[s.key] for s in specs2]
    cells3 = [by_key[s.key] for s in specs3]
    summaries1, summaries2 = summarize_all(cells1), summarize_all(cells2)
    summaries3 = summarize_all(cells3) if cells3 else []
    eval_seconds = time.perf_counter() - started

    meta = {
        "command": command_line(args),
        "episodes per cell": args.episodes,
        "test seeds": f"{EVAL_SEED_BASE}..{EVAL_SEED_BASE + args.episodes - 1} (the same for every planner)",
        "planners": ", ".join(planners),
        **{
            f"{name} checkpoint": kwargs.get(name, {}).get("checkpoint", "shipped default")
            for name in planners
            if name in SHIPPED
        },
        **{
            f"{name} plays with": ", ".join(f"{k}={v}" for k, v in own.items())
            for name in planners
            if (own := planner_scenario_overrides(name, kwargs.get(name, {})))
        },
        "Table 1 maps": ", ".join(s.name for s in scenarios),
        "stress scenario": stress_map.name,
        "speeds": ", ".join(f"{k}x" for k in speeds),
        **(
            {"Table 3": f"unseen suite; generated set seeds {UNSEEN_SEED_BASE}..{UNSEEN_SEED_BASE + args.episodes - 1}"}
            if args.unseen
            else {}
        ),
        **({"obstacle policy": args.obstacle_policy} if args.obstacle_policy else {}),
        **({"observation": "eq. 1 + 4 diagonal cells (beyond the paper)"} if args.diagonals else {}),
        **({"robot actions": args.actions} if args.actions else {}),
        **({"collision reading": args.collision} if args.collision else {}),
        "figure seed": args.seed,
        "machine": f"{platform.machine()}, {platform.python_implementation()} {platform.python_version()}",
    }
    files = write_results(out, "table1", summaries1, cells1, meta)
    files += write_results(out, "table2", summaries2, cells2, meta)
    if cells3:
        files += write_results(out, "table3", summaries3, cells3, meta)

    figures: dict[str, str] = {}
    if args.train:  # the training curves (paper Figs. 3 and 4), drawn by the training run
        for caption, name in (
            ("Fig. 3: training rewards", "fig3_rewards.png"),
            ("Fig. 4: training successes", "fig4_success.png"),
        ):
            if (out / "train" / name).exists():
                figures[caption] = f"train/{name}"
    built = {name: build_planner(name, kwargs.get(name)) for name in planners}
    gif_map = next((s for s in scenarios if s.name == "C"), scenarios[-1])
    jobs = [
        ("Fig. 5: the test maps", "environments.png", lambda p: environments_figure(scenarios, p)),
        (
            f"Fig. 6: trajectories on seed {args.seed}",
            "trajectories.png",
            lambda p: trajectories_figure(scenarios, built, args.seed, p),
        ),
        (
            f"Table 2: success against speed on map {stress_map.name}",
            "stress.png",
            lambda p: stress_figure(summaries2, p, stress_map.name),
        ),
    ]
    for name, planner in built.items():
        gif = f"episode_{gif_map.name}_{name}_{args.seed}.gif"
        jobs.append(
            (
                f"{name} on map {gif_map.name}, seed {args.seed}",
                gif,
                lambda p, pl=planner, n=name: episode_gif(gif_map, pl, n, args.seed, p)[0],
            )
        )
    for caption, name, make in tqdm(jobs, desc="reproduce: figures", unit="fig", disable=args.quiet):
        make(out / name)
        figures[caption] = name
    meta["wall-clock"] = f"{time.perf_counter() - started:.0f} s (evaluation {eval_seconds:.0f} s)"
    report = write_report(
        out / "report.md", summaries1, summaries2, meta, figures, [Path(f).name for f in files], summaries3
    )
    print(table1(summaries1))
    print()
    print(table2(summaries2))
    if summaries3:
        print()
        print(table1(summaries3, paper=False))
    print(f"report: {report}")
    return 0
