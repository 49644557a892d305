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
