"""`marl-nav stress`: Table 2, success against obstacle speed, and its plot with interval bands.

```
marl-nav stress                              # map B, speeds 1x..6x, dqn, dwa, astar, oracle
marl-nav stress --speeds 1-8 --episodes 10   # up to 8x, the paper's 10 episodes per speed
```

The paper does not name the map of its speed test. We default to B: at 1x the paper's DQL
succeeds 10/10 there (as on A and C), B is the middle of the four maps, and its 4 walkers sit near
the direct route, so faster obstacles matter without the narrow wall gaps of C and D dominating.
Writes `table2.json`, `table2.csv` and `stress.png` to --out and prints the table.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from marl_nav.commands.compare import (
    add_eval_arguments,
    check_eval_args,
    meta_of,
    planner_kwargs_from_args,
    planners_from_args,
    scenario_overrides,
)

DEFAULT_SCENARIO = "B"
DEFAULT_SPEEDS = "1-6"


def add_parser(subparsers) -> None:
    p = subparsers.add_parser(
        "stress",
        help="Table 2: success against obstacle speed (1x..6x) with 95%% intervals and a plot",
        description="Evaluate planners on one map with the obstacles 1x..6x as fast as the robot "
        "(k sub-moves per robot step); print Table 2 beside the paper's DQL numbers and plot success "
        "against speed with Wilson 95%% interval bands.",
    )
    p.add_argument(
        "--scenario",
        default=DEFAULT_SCENARIO,
        help=f"map: a shipped name or .toml path (default {DEFAULT_SCENARIO}; the paper's map is unnamed)",
    )
    p.add_argument(
        "--speeds",
        default=DEFAULT_SPEEDS,
        help=f"obstacle speeds: a range 1-8, a list 1,2,4 or both 1-3,6 (default {DEFAULT_SPEEDS})",
    )
    add_eval_arguments(p, default_out="results/stress")
    p.set_defaults(func=run)


def parse_speeds(text: str) -> list[int]:
    """`1-6` -> [1..6], `1,2,4` -> [1, 2, 4], `1-3,6` -> [1, 2, 3, 6]; one-line error otherwise."""
    from marl_nav.scenario import MAX_SPEED

    speeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        lo, sep, hi = part.partition("-")
        try:
            a, b = (int(lo), int(hi)) if sep else (int(part), int(part))
        except ValueError:
            raise ValueError(f"--speeds {text!r}: {part!r} is not an integer or a range like 1-6") from None
        if not 1 <= a <= b <= MAX_SPEED:
            raise ValueError(f"--speeds {text!r}: speeds must be integers in 1..{MAX_SPEED}, ranges low-high")
        speeds += range(a, b + 1)
    return sorted(set(speeds))


def stress_figure(summaries: Sequence[dict], path: str | Path, scenario: str) -> Path:
    """Success rate against obstacle speed, a line and a Wilson 95% band per planner, paper DQL dots."""
    from matplotlib.figure import Figure

    from marl_nav.plotting import save_figure
    from marl_nav.report import PAPER_N, PAPER_TABLE2

    fig = Figure(figsize=(6.8, 3.6), layout="constrained")
    ax = fig.subplots()
    planners = list(dict.fromkeys(s["planner"] for s in summaries))
    for planner in planners:
        rows = sorted((s for s in summaries if s["planner"] == planner), key=lambda s: s["speed"])
        x = [s["speed"] for s in rows]
        y = [100 * s["success"]["rate"] for s in rows]
        lo = [100 * s["success"]["lo"] for s in rows]
        hi = [100 * s["success"]["hi"] for s in rows]
        (line,) = ax.plot(x, y, marker="o", markersize=3, label=planner)
        ax.fill_between(x, lo, hi, color=line.get_color(), alpha=0.2, linewidth=0)
    speeds = sorted({s["speed"] for s in summaries})
    paper = [(k, 100 * PAPER_TABLE2[k] / PAPER_N) for k in speeds if k in PAPER_TABLE2]
    if paper:
        px, py = zip(*paper, strict=True)
        ax.plot(px, py, linestyle="--", marker="s", color="black", markersize=4, label=f"paper DQL (n={PAPER_N})")
    n = summaries[0]["episodes"] if summaries else 0
    ax.set_xlabel("obstacle speed (sub-moves per robot step)")
    ax.set_ylabel("success rate (%)")
    ax.set_title(
        f"map {scenario}: success against obstacle speed, {n} episodes per point, Wilson 95% bands", fontsize=8
    )
    ax.set_xticks(speeds)
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # outside: the lines fill the axes
    return save_figure(fig, path, dpi=130)


def run(args) -> int:
    from marl_nav.evaluation import cell_specs, evaluate, summarize_all, write_results
    from marl_nav.report import table2, table2_details
    from marl_nav.scenario import load_scenario

    check_eval_args(args)
    planners = planners_from_args(args)
    kwargs = planner_kwargs_from_args(args, planners)
    speeds = parse_speeds(args.speeds)
    scenario = load_scenario(args.scenario)
    specs = cell_specs([scenario], planners, speeds=speeds, planner_kwargs=kwargs, overrides=scenario_overrides(args))
    cells = evaluate(specs, episodes=args.episodes, workers=args.workers, progress=not args.quiet, desc="stress")
    summaries = summarize_all(cells)
    meta = meta_of(
        args,
        planners=",".join(planners),
        scenario=scenario.name,
        speeds=speeds,
        planner_args=kwargs,
        **scenario_overrides(args),
    )
    files = write_results(args.out, "table2", summaries, cells, meta)
    files.append(stress_figure(summaries, Path(args.out) / "stress.png", scenario.name))
    print(table2(summaries))
    print()
    print(table2_details(summaries))
    print("wrote " + ", ".join(str(f) for f in files))
    return 0
