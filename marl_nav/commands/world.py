"""The scenario-override flags of every command that takes a scenario, defined once.

```
marl-nav simulate --scenario A --policy astar --actions 5 --collision end
marl-nav compare --actions 9 --diagonals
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
    "lidar_noise",
    "map_noise",
)


def add_world_arguments(p: argparse.ArgumentParser) -> None:
    """--actions, --collision, --observation, --diagonals, --sensing-radius, --observe-speed,
    --observe-goal-field, --lidar-noise, --map-noise (scenario overrides; default: the scenario's values)."""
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


def world_overrides(args) -> dict:
    """The scenario overrides of the world flags given on the command line (none given: {})."""
    out = {}
    for name in WORLD_FIELDS:
        value = getattr(args, name, None)
        if value is not None and value is not False:
            out[name] = value
    return out
