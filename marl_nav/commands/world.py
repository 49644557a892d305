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

from marl_nav.core.constants import ACTION_SETS, COLLISION_READINGS

# flag destination -> scenario field it overrides
WORLD_FIELDS = ("actions", "collision", "diagonals")


def add_world_arguments(p: argparse.ArgumentParser) -> None:
    """--actions, --collision, --diagonals (scenario overrides; default: the scenario's values)."""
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
        " needed by a dqn checkpoint trained with --diagonals)",
    )


def world_overrides(args) -> dict:
    """The scenario overrides of the world flags given on the command line (none given: {})."""
    out = {}
    for name in WORLD_FIELDS:
        value = getattr(args, name, None)
        if value is not None and value is not False:
            out[name] = value
    return out
