"""The evaluation harness: every planner on the same frozen test seeds, summarized with intervals.

| module | what it owns |
|---|---|
| `seeds` | the frozen test, validation and unseen-suite seed ranges |
| `episodes` | playing episodes on the core (one at a time, or batched) and the minimum clearance |
| `cells` | cell specs, planner lookup by name, the worker pool and `evaluate` |
| `summary` | rates with Wilson intervals, means with bootstrap intervals, the oracle ratio |
| `results` | the JSON and CSV result files, written atomically |

```python
from marl_nav.evaluation import cell_specs, evaluate, summarize_all, write_results

cells = evaluate(cell_specs(["A", "B"], ["astar", "dwa", "oracle"]), episodes=100)
write_results("results/mine", "table", summarize_all(cells), cells, meta={})
```
"""

from marl_nav.evaluation.cells import (
    CHUNK,
    Cell,
    CellSpec,
    auto_workers,
    build_planner,
    cell_specs,
    check_planners,
    evaluate,
    make_pool,
    planner_label,
    planner_names,
)
from marl_nav.evaluation.episodes import Episodes, run_batched_episodes, run_episodes, run_planner_episodes
from marl_nav.evaluation.results import write_results
from marl_nav.evaluation.seeds import (
    DEFAULT_EPISODES,
    EVAL_SEED_BASE,
    EVAL_SEED_LIMIT,
    PAPER_EPISODES,
    UNSEEN_LAYOUTS,
    UNSEEN_SEED_BASE,
    VALIDATION_SEED_BASE,
    VALIDATION_SEED_LIMIT,
    eval_seeds,
    unseen_seeds,
    validation_seeds,
)
from marl_nav.evaluation.summary import OUTCOME_NAMES, summarize, summarize_all

__all__ = [
    "CHUNK",
    "DEFAULT_EPISODES",
    "EVAL_SEED_BASE",
    "EVAL_SEED_LIMIT",
    "OUTCOME_NAMES",
    "PAPER_EPISODES",
    "UNSEEN_LAYOUTS",
    "UNSEEN_SEED_BASE",
    "VALIDATION_SEED_BASE",
    "VALIDATION_SEED_LIMIT",
    "Cell",
    "CellSpec",
    "Episodes",
    "auto_workers",
    "build_planner",
    "cell_specs",
    "check_planners",
    "eval_seeds",
    "evaluate",
    "make_pool",
    "planner_label",
    "planner_names",
    "run_batched_episodes",
    "run_episodes",
    "run_planner_episodes",
    "summarize",
    "summarize_all",
    "unseen_seeds",
    "validation_seeds",
    "write_results",
]
