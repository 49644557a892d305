"""Sweeps: a grid of trainings (presets x seeds x scenarios x speeds x any config field or scenario
override), each followed by an evaluation, run on a local process pool or on Ray, resumable, with
cross-seed aggregates (docs/sweeps.md).

| module | what it owns |
|---|---|
| `spec` | the sweep file: parsing, checking, the cells and the reference cells |
| `tasks` | what a worker does for one cell: train or resume, evaluate, write its record |
| `backends` | the local process pool and Ray |
| `summary` | summary.md, aggregates.json and figures, through rliable |

```python
from marl_nav.sweep import load_sweep, run_sweep

sweep = load_sweep("docs/examples/sweeps/tiny.toml")
result = run_sweep(sweep, "runs/tiny")          # or backend="ray", address="auto"
```
"""

from marl_nav.sweep.run import SweepResult, run_sweep
from marl_nav.sweep.spec import (
    TRAINED,
    Evaluation,
    ReferenceCell,
    Sweep,
    SweepError,
    TrainingCell,
    load_sweep,
    parse_sweep,
)

__all__ = [
    "TRAINED",
    "Evaluation",
    "ReferenceCell",
    "Sweep",
    "SweepError",
    "SweepResult",
    "TrainingCell",
    "load_sweep",
    "parse_sweep",
    "run_sweep",
]
