"""What a worker runs for one cell, on any backend: train (or resume), evaluate, write a record.

Folders under the sweep's output DIR:

| path | what |
|---|---|
| `cells/<cell>/` | the run folder of `marl-nav train` (config.json, log.csv, checkpoint.pt, model.pt, ...) |
| `cells/<cell>/evaluation.json`, `.csv` | the evaluation after training (`marl_nav.evaluation.write_results`) |
| `cells/<cell>/attempts.json` | one entry per start of the cell: host, pid, the episode it started from |
| `cells/<cell>/cell.json` | written last: the cell's identity (axes, config, evaluation) and its results |
| `references/<name>/` | a registered planner's evaluation and its `reference.json` |

A seed group (`SeedGroup`: cells that differ only in their seed) trains in one process, in
lockstep (`marl_nav.rl.paper_loop`), each lane in its own cell's folder, then every cell is
evaluated and recorded as a lone cell is.

A cell is done when its record exists and names the same config and evaluation as the sweep file
now does; anything else is run again, resuming from the run's `checkpoint.pt` when there is one,
so a killed worker or sweep loses only what its cells did since their last checkpoint. Every file
is written atomically.
"""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from marl_nav.files import atomic_write_text
from marl_nav.sweep.spec import TRAINED, Evaluation, ReferenceCell, TrainingCell

CELL_RECORD, REFERENCE_RECORD, ATTEMPTS = "cell.json", "reference.json", "attempts.json"
EVALUATION = "evaluation"  # evaluation.json / evaluation.csv


@dataclass(frozen=True)
class RunPlanner:
    """Factory of the planner that plays a cell's trained run (picklable, for the evaluation pool)."""

    run: str
    weights: str = "best"
    name = TRAINED  # the planner's label in the result files

    def __call__(self):
        from marl_nav.models import MODEL
        from marl_nav.policies.registry import make_planner

        path = Path(self.run) if self.weights == "best" else Path(self.run) / MODEL
        return make_planner("dqn", checkpoint=str(path))  # a run folder: best_model.pt, else model.pt


def cell_folder(out: str | Path, cell: TrainingCell) -> Path:
    return Path(out) / "cells" / cell.name


def reference_folder(out: str | Path, reference: ReferenceCell) -> Path:
    return Path(out) / "references" / reference.name


def _jsonable(value) -> object:
    return json.loads(json.dumps(value))


def cell_identity(cell: TrainingCell, evaluation: Evaluation | None) -> dict:
    """What a finished cell must match to count as done on a re-run."""
    return _jsonable(
        {
            "name": cell.name,
            "axes": cell.axes,
            "config": asdict(cell.config),
            "evaluation": evaluation.as_dict() if evaluation else None,
        }
    )


def reference_identity(reference: ReferenceCell, evaluation: Evaluation) -> dict:
    # what the reference computes: not which cells it serves (that grows with the sweep), nor the
    # evaluation fields that concern only the trained planner or other planners
    spec = {k: v for k, v in evaluation.as_dict().items() if k not in ("planners", "planner_args", "weights")}
    return _jsonable({k: v for k, v in asdict(reference).items() if k != "cells"} | {"evaluation": spec})


def read_record(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def finished(folder: Path, record_name: str, identity: dict) -> dict | None:
    """The record of a finished cell with this identity, else None."""
    record = read_record(folder / record_name)
    return record if record is not None and record.get("identity") == identity else None


def _evaluate(folder: Path, planner, kwargs: dict, overrides: dict, evaluation: Evaluation, meta: dict) -> list[dict]:
    """Play `planner` on the evaluation's scenarios and speeds; write evaluation.json/.csv; compact rows."""
    from marl_nav.evaluation import CellSpec, evaluate, summarize_all, write_results
    from marl_nav.scenario import load_scenario

    specs = []
    for name in evaluation.scenarios:
        scenario = load_scenario(name, **overrides)
        for speed in evaluation.speeds or (scenario.speed,):
            specs.append(CellSpec(scenario.with_overrides(speed=int(speed)), planner, dict(kwargs)))
    cells = evaluate(specs, episodes=evaluation.episodes, workers=1, progress=False)
    summaries = summarize_all(cells)
    write_results(folder, EVALUATION, summaries, cells, meta | {"scenario overrides": overrides})
    return [
        {
            "scenario": s["scenario"],
            "speed": s["speed"],
            "planner": s["planner"],
            "episodes": s["episodes"],
            "successes": s["success"]["k"],
            "success": s["success"]["rate"],
            "mean_steps": s["steps"]["mean"] if s["success"]["k"] else None,
        }
        for s in summaries
    ]


def _meta(evaluation: Evaluation, **extra) -> dict:
    from marl_nav.evaluation import EVAL_SEED_BASE

    return {
        "episodes per cell": evaluation.episodes,
        "test seeds": f"{EVAL_SEED_BASE}..{EVAL_SEED_BASE + evaluation.episodes - 1}",
        **extra,
    }


def _start_attempt(folder: Path, start_episode: int) -> list[dict]:
    attempts = (read_record(folder / ATTEMPTS) or {}).get("attempts", [])
    attempts.append(
        {"host": socket.gethostname(), "pid": os.getpid(), "start_episode": start_episode, "started": time.time()}
    )
    atomic_write_text(folder / ATTEMPTS, json.dumps({"attempts": attempts}, indent=1) + "\n")
    return attempts


@dataclass(frozen=True)
class SeedGroup:
    """Training cells that differ only in their seed, trained as one lockstep job of the lean loop
    (`marl-nav train --preset paper --seeds ...`, `marl_nav.rl.paper_loop`): one process, one
    lane per cell, each lane writing its own cell's run folder. A lane equals the cell's run on
    its own, byte for byte, so grouping changes where cells run, not what they write."""

    cells: tuple[TrainingCell, ...]

    @property
    def name(self) -> str:
        return f"{self.cells[0].name} and {len(self.cells) - 1} more"


def _starting_episode(folder: Path, resume: bool) -> int:
    from marl_nav.rl.runlog import EpisodeLog

    return len(EpisodeLog.read(folder / "log.csv")) if resume and (folder / "log.csv").is_file() else 0


def _record_cell(out: str, cell: TrainingCell, evaluation: Evaluation | None, summary: dict, attempts) -> dict:
    """Evaluate a trained cell and write its cell.json, the last file of a finished cell."""
    from marl_nav.rl.config import scenario_overrides

    folder = cell_folder(out, cell)
    rows = []
    if evaluation is not None and TRAINED in evaluation.planners:
        planner = RunPlanner(str(folder), evaluation.weights)
        meta = _meta(evaluation, cell=cell.name, axes=cell.axes, weights=evaluation.weights)
        rows = _evaluate(folder, planner, {}, scenario_overrides(cell.config), evaluation, meta)
    record = {
        "identity": cell_identity(cell, evaluation),
        "train": {
            key: summary[key]
            for key in ("episodes", "env_steps", "updates", "wall_seconds", "cpu_seconds", "success_last_100")
        },
        "selection": summary.get("selection") or {},
        "evaluation": rows,
        "attempts": attempts,
    }
    atomic_write_text(folder / CELL_RECORD, json.dumps(record, indent=1) + "\n")
    return record


def run_training_cell(out: str, cell: TrainingCell, evaluation: Evaluation | None) -> dict:
    """Train the cell (resuming from its checkpoint if it has one), evaluate it, write cell.json."""
    from marl_nav.models import CHECKPOINT
    from marl_nav.rl.train import train

    folder = cell_folder(out, cell)
    if (done := finished(folder, CELL_RECORD, cell_identity(cell, evaluation))) is not None:
        return done
    folder.mkdir(parents=True, exist_ok=True)
    resume = (folder / CHECKPOINT).is_file()
    attempts = _start_attempt(folder, _starting_episode(folder, resume))
    summary = train(cell.config, folder, resume=resume, progress=False)
    return _record_cell(out, cell, evaluation, summary, attempts)


def run_seed_group(out: str, group: SeedGroup, evaluation: Evaluation | None) -> list[dict]:
    """Train a seed group in lockstep (each lane resuming from its own checkpoint if it has one),
    then evaluate every cell and write its cell.json; returns the cells' records in order."""
    from marl_nav.models import CHECKPOINT
    from marl_nav.rl import paper_loop

    records: dict[str, dict] = {}
    todo = []
    for cell in group.cells:
        done = finished(cell_folder(out, cell), CELL_RECORD, cell_identity(cell, evaluation))
        if done is not None:
            records[cell.name] = done
        else:
            todo.append(cell)
    if todo:
        folders = [cell_folder(out, cell) for cell in todo]
        resume = [(folder / CHECKPOINT).is_file() for folder in folders]
        attempts = []
        for folder, resumed in zip(folders, resume, strict=True):
            folder.mkdir(parents=True, exist_ok=True)
            attempts.append(_start_attempt(folder, _starting_episode(folder, resumed)))
        summaries = paper_loop.run([cell.config for cell in todo], folders, resume=resume, progress=False)
        for cell, summary, tries in zip(todo, summaries, attempts, strict=True):
            records[cell.name] = _record_cell(out, cell, evaluation, summary, tries)
    return [records[cell.name] for cell in group.cells]


def run_reference(out: str, reference: ReferenceCell, evaluation: Evaluation) -> dict:
    """Evaluate a registered planner beside the cells it serves; write reference.json."""
    folder, identity = reference_folder(out, reference), reference_identity(reference, evaluation)
    if (done := finished(folder, REFERENCE_RECORD, identity)) is not None:
        return done
    folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    meta = _meta(evaluation, reference=reference.name, planner_args=reference.planner_args)
    rows = _evaluate(folder, reference.planner, reference.planner_args, reference.overrides, evaluation, meta)
    record = {
        "identity": identity,
        "evaluation": rows,
        "cells": list(reference.cells),
        "wall_seconds": round(time.perf_counter() - start, 2),
    }
    atomic_write_text(folder / REFERENCE_RECORD, json.dumps(record, indent=1) + "\n")
    return record
