"""Summaries of evaluated cells: rates with Wilson intervals, means with bootstrap intervals, the oracle ratio."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from marl_nav import core
from marl_nav.evaluation.cells import Cell
from marl_nav.stats import bootstrap_mean_ci, mean_or_nan, wilson_interval

OUTCOME_NAMES = {int(o): o.name.lower() for o in core.Outcome}


def _rate(k: int, n: int) -> dict:
    lo, hi = wilson_interval(k, n)
    return {"k": int(k), "n": int(n), "rate": k / n if n else math.nan, "lo": lo, "hi": hi}


def _mean(values) -> dict:
    lo, hi = bootstrap_mean_ci(values)
    return {"mean": mean_or_nan(values), "lo": lo, "hi": hi, "n": int(np.size(values))}


def summarize(cell: Cell, oracle: Cell | None = None) -> dict:
    """Rates with Wilson 95% intervals, means with bootstrap 95% intervals, the oracle ratio.

    success / collision / timeout: counts, rates and intervals (collision: static, off-grid or
    dynamic; also split by kind). steps: mean robot steps over successful episodes. oracle_ratio:
    mean of oracle steps / planner steps over seeds both solved (1 = as short as possible).
    min_clearance: mean over all episodes of the minimum clearance (module docstring).
    plan_ms_per_step: planner time per robot step, in milliseconds.
    """
    ep = cell.episodes
    n = len(ep.seeds)
    success = ep.outcome == core.Outcome.SUCCESS
    collision = np.isin(ep.outcome, [int(c) for c in core.COLLISIONS])
    timeout = ep.outcome == core.Outcome.TIMEOUT
    summary = {
        "scenario": cell.scenario,
        "planner": cell.planner,
        "speed": cell.speed,
        "episodes": n,
        "seeds": [int(ep.seeds[0]), int(ep.seeds[-1])] if n else [],
        "success": _rate(int(success.sum()), n),
        "collision": _rate(int(collision.sum()), n),
        "timeout": _rate(int(timeout.sum()), n),
        "collision_kinds": {
            OUTCOME_NAMES[int(c)].removeprefix("collision_"): int((ep.outcome == c).sum()) for c in core.COLLISIONS
        },
        "steps": _mean(ep.steps[success]),
        "min_clearance": _mean(ep.min_clearance[np.isfinite(ep.min_clearance)]),
        "plan_ms_per_step": 1000.0 * ep.plan_seconds / max(1, int(ep.steps.sum())),
        "oracle_ratio": None,
    }
    if oracle is not None:
        o = oracle.episodes
        if not np.array_equal(o.seeds, ep.seeds):
            raise ValueError(f"oracle cell {oracle.scenario}/{oracle.speed}x was played on other seeds")
        both = success & (o.outcome == core.Outcome.SUCCESS)
        ratio = o.steps[both] / ep.steps[both]
        summary["oracle_ratio"] = _mean(ratio)
        summary["oracle_success"] = _rate(int((o.outcome == core.Outcome.SUCCESS).sum()), n)
    return summary


def summarize_all(cells: Sequence[Cell], oracle_name: str = "oracle") -> list[dict]:
    """Summaries of every cell, each paired with the oracle cell of its scenario and speed, if any."""
    oracles = {(c.scenario, c.speed): c for c in cells if c.planner == oracle_name}
    return [summarize(c, oracles.get((c.scenario, c.speed))) for c in cells]
