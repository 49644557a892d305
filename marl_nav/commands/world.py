"""The scenario-override flags of every command that takes a scenario, defined once.

```
marl-nav simulate --scenario A --policy astar --actions 5 --collision end
marl-nav compare --actions 9 --diagonals
marl-nav simulate --scenario train --speed-range 1 6 --n-obstacles 2 8 --random-start-goal
```

Each flag overrides one scenario field (docs/scenarios.md, docs/env-spec.md); a flag not given
leaves the scenario's own value. `world_overrides(args)` gives the `**overrides` of
`marl_nav.load_scenario` / `marl_nav.parallel_env` for the flags given.
"""

from __future__ import annotations

import argparse

from marl_nav.core.constants import ACTION_SETS, COLLISION_READINGS, OBSERVATIONS

# the scenario fields the flags override (flag: --the-field-name)
WORLD_FIELDS = (
    "actions",
    "collision",
    "observation",
    "diagonals",
    "sensing_radius",
    "observe_speed",
    "observe_goal_field",
    "observe_forecast",
    "lidar_noise",
    "map_noise",
)


def add_world_arguments(p: argparse.ArgumentParser) -> None:
    """--actions, --collision, --observation, --diagonals, --sensing-radius, --observe-speed,
    --observe-goal-field, --lidar-noise, --map-noise, and the randomized tasks' --speed-range,
    --n-obstacles, --random-start-goal, --min-start-goal-distance (scenario overrides; default:
    the scenario's values)."""
    g = p.add_argument_group("world options (override the scenario's fields; default: the scenario's)")
    g.add_argument(
        "--actions",
        type=int,
        choices=sorted(ACTION_SETS),
        default=None,
        help="robot action set: 4 (paper: right, left, up, down), 5 (+ wait), 8 (+ the 4 diagonal moves), 9 (both)",
    )
    g.add_argument(
        "--collision",
        choices=COLLISION_READINGS,
        default=None,
        help="dynamic-collision reading: swept (paper: any sub-step), end (sub-steps 0 and k), "
        "enter (only walking into a walker; walkers avoid the robot's cell)",
    )
    g.add_argument(
        "--diagonals",
        action="store_true",
        help="beyond the paper: the robot also senses walkers on its 4 diagonal cells (observation 8 -> 12;"
        " needed by a dqn checkpoint trained with --diagonals); the same as --observation diagonals",
    )
    g.add_argument(
        "--observation",
        choices=OBSERVATIONS,
        default=None,
        help="robot observation: paper (eq. 1, 8 values), diagonals (12), local (an egocentric window of"
        " static, walkers now, walkers one step earlier; docs/env-spec.md section 10)",
    )
    g.add_argument(
        "--sensing-radius", type=int, default=None, metavar="R", help="with --observation local: the window's R"
    )
    g.add_argument("--observe-speed", action="store_true", help="with --observation local: append the speed k / 16")
    g.add_argument(
        "--observe-goal-field",
        action="store_true",
        help="with --observation local: a channel of static shortest-path distances to the goal",
    )
    g.add_argument(
        "--observe-forecast",
        action="store_true",
        help="with --observation local: append the walker forecast of the robot's next cells (10 entries;"
        " docs/env-spec.md section 10)",
    )
    g.add_argument(
        "--lidar-noise",
        type=float,
        default=None,
        metavar="P",
        help="probability that each beam reading is replaced by a uniform valid one (paper/diagonals)",
    )
    g.add_argument(
        "--map-noise",
        type=float,
        default=None,
        metavar="P",
        help="with --observation local: probability that each free cell of the walker layers flips",
    )
    t = p.add_argument_group("randomized tasks (drawn per episode from its seed; docs/scenarios.md)")
    t.add_argument(
        "--speed-range",
        type=int,
        nargs=2,
        default=None,
        metavar=("LO", "HI"),
        help="walker speed k drawn per episode in LO..HI (the paper's variable-speed training); overrides --speed",
    )
    t.add_argument(
        "--n-obstacles",
        type=int,
        nargs="+",
        default=None,
        metavar="N",
        help="a [generator] scenario's walker count: N, or LO HI drawn per episode",
    )
    t.add_argument(
        "--random-start-goal",
        action="store_true",
        help="a [generator] scenario draws start and goal per episode (see --min-start-goal-distance)",
    )
    t.add_argument(
        "--min-start-goal-distance",
        type=int,
        default=None,
        metavar="D",
        help="with --random-start-goal: the least Manhattan distance of start and goal (default 14)",
    )
    t.add_argument(
        "--maze-share",
        type=float,
        default=None,
        metavar="P",
        help="a [generator] scenario draws a depth-first maze instead of random walls in this share of episodes",
    )
    t.add_argument(
        "--maze-openings",
        type=int,
        default=None,
        metavar="N",
        help="with --maze-share: walls a maze knocks down beyond its spanning tree (default 3)",
    )
    t.add_argument(
        "--rows-share",
        type=float,
        default=None,
        metavar="P",
        help="a [generator] scenario draws 2-3 wall rows with 1-3 gaps each instead of random walls in this share"
        " of episodes (the share after --maze-share's)",
    )


def world_overrides(args) -> dict:
    """The scenario overrides of the world flags given on the command line (none given: {})."""
    out = {}
    for name in WORLD_FIELDS:
        value = getattr(args, name, None)
        if value is not None and value is not False:
            out[name] = value
    if getattr(args, "speed_range", None) is not None:
        out["speed"] = list(args.speed_range)
    count = getattr(args, "n_obstacles", None)
    if count is not None:
        if len(count) not in (1, 2):
            raise SystemExit(f"--n-obstacles: give N or LO HI, got {' '.join(map(str, count))}")
        out["n_obstacles"] = count[0] if len(count) == 1 else list(count)
    for name in ("random_start_goal", "min_start_goal_distance", "maze_share", "maze_openings", "rows_share"):
        value = getattr(args, name, None)
        if value is not None and value is not False:
            out[name] = value
    return out
