"""Result files of an evaluation: `<name>.json` (meta, summaries, per-episode outcomes) and `<name>.csv`."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from marl_nav.evaluation.cells import Cell
from marl_nav.evaluation.summary import OUTCOME_NAMES
from marl_nav.files import atomic_write_text


def _jsonable(value):
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None  # JSON has no NaN / inf
    return value


CSV_COLUMNS = [
    "scenario", "planner", "speed", "episodes",
    "success", "success_lo", "success_hi", "collision", "collision_lo", "collision_hi",
    "timeout", "timeout_lo", "timeout_hi", "steps_mean", "steps_lo", "steps_hi",
    "oracle_ratio", "oracle_ratio_lo", "oracle_ratio_hi", "min_clearance", "min_clearance_lo",
    "min_clearance_hi", "plan_ms_per_step",
]  # fmt: skip


def csv_row(s: dict) -> list:
    row = [s["scenario"], s["planner"], s["speed"], s["episodes"]]
    for key in ("success", "collision", "timeout"):
        row += [s[key]["rate"], s[key]["lo"], s[key]["hi"]]
    for key in ("steps", "oracle_ratio", "min_clearance"):
        m = s.get(key) or {"mean": math.nan, "lo": math.nan, "hi": math.nan}
        row += [m["mean"], m["lo"], m["hi"]]
    row.append(s["plan_ms_per_step"])
    return row


def write_results(out_dir: str | Path, name: str, summaries: list[dict], cells: list[Cell], meta: dict) -> list[Path]:
    """`<name>.json` (meta, summaries, per-episode outcomes and steps) and `<name>.csv`, atomically."""
    out_dir = Path(out_dir)
    episodes = [
        {
            "scenario": c.scenario,
            "planner": c.planner,
            "speed": c.speed,
            "first_seed": int(c.episodes.seeds[0]),
            "outcome": [OUTCOME_NAMES[int(o)] for o in c.episodes.outcome],
            "steps": c.episodes.steps.tolist(),
            "min_clearance": c.episodes.min_clearance.tolist(),
        }
        for c in cells
    ]
    doc = _jsonable({"meta": meta, "cells": summaries, "episodes": episodes})
    json_path = atomic_write_text(out_dir / f"{name}.json", json.dumps(doc, indent=1) + "\n")
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for s in summaries:
        writer.writerow(["" if isinstance(v, float) and not math.isfinite(v) else v for v in csv_row(s)])
    csv_path = atomic_write_text(out_dir / f"{name}.csv", buf.getvalue())
    return [json_path, csv_path]
