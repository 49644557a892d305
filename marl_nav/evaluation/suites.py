"""Named sets of maps beyond the paper's A-D: `marl-nav compare --suite NAME`.

`unseen`: every hand-made map of `scenarios/unseen/` (shapes the `train` generator does not draw:
a pocket, a doorway, a corridor, other corners, a crowd, a maze, a start inside a ring), each on
the test seeds, plus the generated set `unseen/generated`: the training generator's layouts on the
frozen seeds 3_000_000 + i (`unseen_seeds`), one episode per layout, reported as the row
`generated` with its own interval.

```python
from marl_nav.evaluation import evaluate, summarize_all
from marl_nav.evaluation.suites import suite_specs

cells = evaluate(suite_specs("unseen", ["astar", "oracle"], episodes=100), episodes=100)
```
"""

from __future__ import annotations

from collections.abc import Sequence

from marl_nav.evaluation.cells import CellSpec, cell_specs
from marl_nav.evaluation.seeds import UNSEEN_SEED_BASE, unseen_seeds
from marl_nav.scenario import list_scenarios, load_scenario

SUITES = ("unseen",)
GENERATED = "unseen/generated"  # the generated set's scenario file


def unseen_maps() -> list[str]:
    """The hand-made maps of the unseen suite, as `load_scenario` names (`unseen/pocket`, ...)."""
    return [name for name in list_scenarios() if name.startswith("unseen/") and name != GENERATED]


def suite_specs(
    suite: str,
    planners: Sequence[str],
    episodes: int,
    speeds: Sequence[int] = (1,),
    planner_kwargs: dict[str, dict] | None = None,
    overrides: dict | None = None,
) -> list[CellSpec]:
    """The cells of `suite`: its hand-made maps on the test seeds, the generated set on its own seeds."""
    if suite not in SUITES:
        raise ValueError(f"--suite {suite!r}: unknown suite; allowed: {', '.join(SUITES)}")
    unseen_seeds(episodes)  # more episodes than the frozen set has layouts: a one-line error
    overrides = overrides or {}
    maps = [load_scenario(name) for name in unseen_maps()]
    specs = cell_specs(maps, planners, speeds=speeds, planner_kwargs=planner_kwargs, overrides=overrides)
    generated = load_scenario(GENERATED)
    specs += cell_specs([generated], planners, speeds, planner_kwargs, seed_base=UNSEEN_SEED_BASE, overrides=overrides)
    return specs
