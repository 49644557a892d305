"""`marl-nav scenarios list | show NAME | validate FILE...`: inspect and check scenario files."""

from __future__ import annotations

import sys
from pathlib import Path

from marl_nav.commands.world import add_world_arguments, world_overrides
from marl_nav.core import describe_actions
from marl_nav.scenario import Scenario, ScenarioError, list_scenarios, load_scenario, shortest_path_length


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "scenarios",
        help="list, show and validate scenarios",
        description="List the shipped scenarios, show one (ASCII map, parameters, PNG), or validate scenario files.",
    )
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")

    p = sub.add_parser("list", help="the shipped scenarios with their sizes and obstacle counts")
    p.set_defaults(func=run_list)

    p = sub.add_parser("show", help="print scenarios' maps and parameters; --png draws them")
    p.add_argument(
        "scenarios",
        nargs="+",
        metavar="SCENARIO",
        help="shipped names (A, B, C, D, train, unseen/pocket, ...: see `scenarios list`) or paths to .toml files",
    )
    p.add_argument(
        "--png",
        nargs="?",
        const="",
        default=None,
        metavar="PATH",
        help="also write a picture, one panel per scenario (or per sample layout); "
        "without PATH: scenario_<names>.png in the current directory",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="layout seed of a generated scenario such as train (first sample; default 0)",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=None,
        help="sample layouts of a generated scenario to print and draw, seeds SEED.. (default 4; fixed maps: 1)",
    )
    add_world_arguments(p)
    p.set_defaults(func=run_show)

    p = sub.add_parser("validate", help="check scenario files: OK or a one-line error each")
    p.add_argument("files", nargs="+", metavar="FILE", help="scenario .toml files (or shipped names)")
    add_world_arguments(p)
    p.set_defaults(func=run_validate)


def summary(s: Scenario) -> dict[str, str]:
    """The columns of `scenarios list` for one scenario."""
    if s.generator is not None:
        lo, hi = s.generator.wall_density
        static = f"{lo:.0%}-{hi:.0%} of free"
        path = "-"
    else:
        static = str(int(s.walls.sum()))
        path = str(shortest_path_length(s.walls, s.start, s.goal))
    return {
        "name": s.name,
        "size": f"{s.width}x{s.height}",
        "static": static,
        "dynamic": _drawn(s.n_obstacles, s.generator.n_obstacles_range if s.generator else None),
        "path": path,
        "speed": _drawn(s.speed, s.speed_range)
        + (f" (weights {':'.join(f'{w:g}' for w in s.speed_weights)})" if s.speed_weights else ""),
        "policy": s.obstacle_policy,
        "description": s.description,
    }


def _drawn(value: int, bounds: tuple[int, int] | None) -> str:
    """`6`, or `2-8` for a range drawn per episode."""
    return f"{bounds[0]}-{bounds[1]}" if bounds else str(value)


def run_list(args) -> int:
    rows = [{**summary(load_scenario(name)), "name": name} for name in list_scenarios()]  # the name to load it by
    header = {
        "name": "name",
        "size": "size",
        "static": "static cells",
        "dynamic": "dynamic",
        "path": "path",
        "speed": "speed",
        "policy": "policy",
        "description": "description",
    }
    widths = {k: max(len(r[k]) for r in [header, *rows]) for k in header}
    for r in [header, *rows]:
        print("  ".join(r[k].ljust(widths[k]) for k in header).rstrip())
    return 0


def describe(s: Scenario) -> str:
    """Parameters of a scenario, one per line."""
    r = s.rewards
    lines = [
        f"scenario     {s.name}: {s.description}",
        f"file         {s.source}",
        f"grid         {s.width} x {s.height}, "
        + (
            f"start and goal drawn per episode, at least {s.generator.min_start_goal_distance} apart (Manhattan)"
            if s.generator and s.generator.random_start_goal
            else f"start {s.start}, goal {s.goal}"
        ),
        f"static       {summary(s)['static']} cells" + (", drawn per episode" if s.generator else ""),
        "path         "
        + (
            "depends on the layout (every layout drawn has one)"
            if s.generator
            else f"{summary(s)['path']} moves from start to goal around the static obstacles"
        ),
        f"dynamic      {summary(s)['dynamic']} obstacles, policy {s.obstacle_policy}, speed k = {summary(s)['speed']}"
        + (" (ranges drawn per episode)" if "-" in summary(s)["dynamic"] + summary(s)["speed"] else ""),
        f"max_steps    {s.max_steps}",
        f"lidar_range  {s.lidar_range}",
        f"robot        {s.actions} actions ({describe_actions(s.actions)}), collision reading {s.collision}"
        + (", diagonal sensing" if s.diagonals else ""),
        f"rewards      goal {r.goal:+g}, collision {r.collision:+g}, closer {r.closer:+g}, "
        f"farther {r.farther:+g}, unchanged {r.unchanged:+g}",
    ]
    if s.generator is not None:
        g = s.generator
        lines.append(
            f"generator    wall_density {g.wall_density[0]:g}..{g.wall_density[1]:g}, "
            f"n_obstacles {summary(s)['dynamic']}, clearance {g.clearance} (new layout per episode seed)"
            + (f", mazes in {g.maze_share:.0%} of episodes ({g.maze_openings} openings)" if g.maze_share else "")
            + (f", wall rows in {g.rows_share:.0%} of episodes" if g.rows_share else "")
        )
    return "\n".join(lines)


def layout_ascii(s: Scenario, seed: int) -> str:
    """The t = 0 layout of episode `seed` as a scenario map (for a generated scenario)."""
    from dataclasses import replace

    state = s.initial_state([seed])
    walkers = state.obstacles[0][state.obstacles[0, :, 0] >= 0]  # absent walkers (core.ABSENT) are not drawn
    start, goal = (tuple(int(v) for v in cell) for cell in (state.robot[0], state.goal[0]))
    fixed = replace(
        s, walls=state.walls[0], start=start, goal=goal, obstacles=tuple(map(tuple, walkers.tolist())), generator=None
    )
    return fixed.ascii()


def run_show(args) -> int:
    if args.samples is not None and args.samples < 1:
        raise ValueError(f"--samples: must be >= 1, got {args.samples}")
    loaded = [load_scenario(name, **world_overrides(args)) for name in args.scenarios]
    panels: list[tuple[Scenario, int]] = []  # (scenario, layout seed) per picture panel
    for k, s in enumerate(loaded):
        if k:
            print()
        print(describe(s))
        print()
        if s.generator is None:
            print(s.ascii())
            panels.append((s, args.seed))
            continue
        n = args.samples if args.samples is not None else 4
        for seed in range(args.seed, args.seed + n):
            state = s.initial_state([seed])
            walls = state.walls[0]
            moves = shortest_path_length(walls, state.robot[0], state.goal[0])
            print(f"layout for seed {seed} ({int(walls.sum())} static cells, path {moves} moves):")
            print(layout_ascii(s, seed))
            print()
            panels.append((s, seed))
    if args.png is not None:
        from marl_nav.plotting import scenario_figure, scenario_title

        path = Path(args.png or f"scenario_{'_'.join(s.name for s in loaded)}.png")
        titles = [
            scenario_title(s, s.initial_state([seed])) + (f", seed {seed}" if s.generator else "") for s, seed in panels
        ]
        scenarios = [s for s, _ in panels]
        seeds = [seed for _, seed in panels]
        scenario_figure(scenarios, path, seeds=seeds, titles=titles, cols=min(len(panels), 4))
        print(f"wrote {path}")
    return 0


def run_validate(args) -> int:
    failed = 0
    for name in args.files:
        try:
            s = load_scenario(name, **world_overrides(args))
        except ScenarioError as err:
            failed += 1
            print(err, file=sys.stderr)
            continue
        info = summary(s)
        print(f"{s.source}: OK ({s.name}: {info['size']}, {info['static']} static, {info['dynamic']} dynamic)")
    return 1 if failed else 0
