"""Robot planners by name: the one place the CLI and the evaluation look a planner up.

`PLANNERS` maps a name to a factory `(**kwargs) -> Planner`. A planner module adds itself with
one line here; a factory that needs heavy imports (torch for a learned policy) imports inside
the factory, so `import policies` stays light:

```python
def _dqn(**kwargs):
    from marl_nav.policies.dqn import DQNPlanner  # torch only when asked for

    return DQNPlanner(**kwargs)

PLANNERS["dqn"] = _dqn


```
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any

from marl_nav.policies.astar import AStarPlanner
from marl_nav.policies.astar_beams import AStarBeamsPlanner
from marl_nav.policies.dwa import DWAPlanner
from marl_nav.policies.hindsight import HindsightPlanner
from marl_nav.policies.oracle import OraclePlanner
from marl_nav.policies.planner import Planner, RandomPlanner

PLANNERS: dict[str, Callable[..., Planner]] = {
    "random": RandomPlanner,
    "astar": AStarPlanner,
    "astar-beams": AStarBeamsPlanner,
    "dwa": DWAPlanner,
    "oracle": OraclePlanner,
    "hindsight": HindsightPlanner,
}


def _dqn(checkpoint: str | None = None) -> Planner:
    from marl_nav.policies.dqn import DQNPlanner  # torch only when asked for

    return DQNPlanner(checkpoint)


PLANNERS["dqn"] = _dqn


def _robust(checkpoint: str | None = None) -> Planner:
    from marl_nav.policies.robust import RobustPlanner  # torch only when asked for

    return RobustPlanner(checkpoint)


PLANNERS["robust"] = _robust


def _ppo(checkpoint: str | None = None, shield: bool = False, shield_depth: int = 1, shield_max_speed: int = 0):
    from marl_nav.policies.ppo import PPOPlanner  # torch only when asked for

    return PPOPlanner(checkpoint, shield, shield_depth, shield_max_speed)


PLANNERS["ppo"] = _ppo


def _ppo_nav(checkpoint: str | None = None, shield: bool = True, shield_depth: int = 2, shield_max_speed: int = 0):
    from marl_nav.policies.ppo import NAVIGATOR_CHECKPOINT, PPOPlanner  # torch only when asked for

    return PPOPlanner(
        NAVIGATOR_CHECKPOINT if checkpoint is None else checkpoint, shield, shield_depth, shield_max_speed
    )


PLANNERS["ppo-nav"] = _ppo_nav  # the 1x navigator: another shipped PPO run, played with the look-ahead


def _ppo_speed(checkpoint: str | None = None, shield: bool = True, shield_depth: int = 2, shield_max_speed: int = 3):
    from marl_nav.policies.ppo import SPEED_CHECKPOINT, PPOPlanner  # torch only when asked for

    return PPOPlanner(SPEED_CHECKPOINT if checkpoint is None else checkpoint, shield, shield_depth, shield_max_speed)


# fast walkers: an 11x11 window and the walker forecast; the look-ahead only up to 3x, where it paid
# on held-out episodes (scripts/shield_speed_validation.py, docs/training.md)
PLANNERS["ppo-speed"] = _ppo_speed


def _imitate(
    checkpoint: str | None = None,
    members: int = 3,
    shield: bool = True,
    shield_depth: int = 2,
    shield_max_speed: int = 0,
):
    from pathlib import Path

    from marl_nav.policies.ppo import IMITATE_CHECKPOINT, PPOPlanner, round_snapshots  # torch only when asked for

    run = IMITATE_CHECKPOINT if checkpoint is None else checkpoint
    if Path(run).is_dir():  # a DAgger run: its last `members` round snapshots as one policy
        run = round_snapshots(run, members)
    return PPOPlanner(run, shield, shield_depth, shield_max_speed)


# the actor that learned to act as `hindsight` with its own 11x11 window (`--preset imitate`, DAgger):
# the last three rounds' snapshots as one policy, under the look-ahead it drove its rounds with
PLANNERS["imitate"] = _imitate


def _descent(radius: int = 3, shield: bool = True, shield_depth: int = 1) -> Planner:
    from marl_nav.policies.descent import DescentPlanner  # its shield needs torch

    return DescentPlanner(radius, shield, shield_depth)


PLANNERS["descent"] = _descent

# Learned planners and their shipped run folders (policies/checkpoints/<folder>): `reproduce`
# evaluates every one whose folder is shipped. A learned planner that reads another observation
# than the scenario's default says which in its `scenario_overrides` (observation layout and
# action set, e.g. `marl_nav.policies.robust.LearnedLayout`); the evaluation harness applies them
# to that planner's episodes only. A new one (e.g. `ppo`) adds its factory to PLANNERS and its
# folder here.
SHIPPED = {
    "dqn": "paper-s0",
    "robust": "robust",
    "ppo": "ppo",
    "ppo-nav": "ppo-nav",
    "ppo-speed": "ppo-speed",
    "imitate": "imitate",
}


def shipped(name: str) -> bool:
    """Whether planner `name` is registered and, if learned, its default checkpoint is shipped."""
    if name not in PLANNERS:
        return False
    if name not in SHIPPED:
        return True
    from importlib import resources

    return (resources.files("marl_nav.policies") / "checkpoints" / SHIPPED[name]).is_dir()


def planner_names() -> list[str]:
    """Registered planner names, sorted."""
    return sorted(PLANNERS)


def make_planner(name: str, **kwargs: Any) -> Planner:
    """A new planner `name` built with `kwargs`; an unknown name raises a one-line ValueError."""
    if name not in PLANNERS:
        raise ValueError(f"unknown planner {name!r}; allowed: {', '.join(planner_names())}")
    factory = PLANNERS[name]
    try:
        inspect.signature(factory).bind(**kwargs)
    except TypeError as err:
        # a wrong keyword (e.g. from `--policy-arg`) is a user error: one line, no traceback
        raise ValueError(f"planner {name!r}: bad arguments {kwargs!r}: {err}") from None
    return factory(**kwargs)
