"""Cells (scenario x planner x speed) and their evaluation on a pool of worker processes.

A *cell* is one (scenario, planner, obstacle speed) combination played for n episodes, on the
seeds `eval_seeds(n)` = 1_000_000, 1_000_001, ... (docs/evaluation.md), or from another frozen base
(`CellSpec.seed_base`: the unseen suite's generated set plays 3_000_000, ...). Every planner of a
scenario and speed meets the same seeds, hence the same obstacle trajectories (they do not
depend on the robot), so per-seed comparisons, in particular against the oracle, are paired.

`evaluate` splits cells into chunks of seeds and runs them on a pool of worker processes
(default: one per core), with a tqdm bar over episodes.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from marl_nav.evaluation.episodes import Episodes, run_episodes
from marl_nav.evaluation.seeds import DEFAULT_EPISODES, EVAL_SEED_BASE, eval_seeds
from marl_nav.scenario import Scenario, load_scenario

CHUNK = 100  # episodes per task: small enough to balance two workers, large enough to batch the DQN


def planner_names() -> list[str]:
    """Names of the registered robot planners (marl_nav.policies.registry.PLANNERS)."""
    from marl_nav.policies.registry import PLANNERS

    return sorted(PLANNERS)


def check_planners(names: Sequence[str]) -> None:
    """One-line error for an unknown planner name."""
    known = planner_names()
    unknown = [repr(name) for name in names if name not in known]
    if unknown:
        raise ValueError(f"unknown policy {', '.join(unknown)}; allowed: {', '.join(known)}")


def build_planner(planner: str | Callable, kwargs: dict | None = None):
    """A planner from a registered name (with its options) or a factory callable."""
    if isinstance(planner, str):
        from marl_nav.policies.registry import make_planner

        return make_planner(planner, **(kwargs or {}))
    return planner(**(kwargs or {}))


def planner_label(planner: str | Callable) -> str:
    return planner if isinstance(planner, str) else getattr(planner, "name", getattr(planner, "__name__", "planner"))


@dataclass
class CellSpec:
    """What to evaluate: a scenario (obstacle speed applied), a planner and its options."""

    scenario: Scenario
    planner: str | Callable  # a registered name, or a picklable factory returning a planner
    planner_kwargs: dict = field(default_factory=dict)
    seed_base: int = EVAL_SEED_BASE  # the cell plays seeds seed_base + i, i < n

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.scenario.name, planner_label(self.planner), int(self.scenario.speed))


@dataclass
class Cell:
    """One evaluated cell: its spec and the episodes."""

    scenario: str
    planner: str
    speed: int
    episodes: Episodes


_WORKER_PLANNERS: dict = {}  # per process: planners built once and reused across chunks


def _worker_init() -> None:
    # one process per core: intra-op threads (torch, BLAS) would only contend; set before any import
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ[var] = "1"


def _cached_planner(planner: str | Callable, kwargs: dict):
    # a factory by its repr, not its label: two factories of one name (two runs' networks) are two planners
    name = planner if isinstance(planner, str) else repr(planner)
    key = (name, json.dumps(kwargs, sort_keys=True, default=str))
    built = _WORKER_PLANNERS.get(key)
    if built is None:
        built = _WORKER_PLANNERS[key] = build_planner(planner, kwargs)
    return built


def planner_scenario_overrides(planner: str | Callable, kwargs: dict | None = None) -> dict:
    """The scenario settings a planner plays with (`scenario_overrides`: a learned planner's
    observation layout and action set); {} for a planner that plays any scenario as it is."""
    return dict(getattr(_cached_planner(planner, kwargs or {}), "scenario_overrides", None) or {})


def _run_chunk(spec: CellSpec, seeds: np.ndarray) -> Episodes:
    return run_episodes(spec.scenario, _cached_planner(spec.planner, spec.planner_kwargs), seeds)


POOL_MIN_EPISODES = 4000  # below this, spawning workers (imports, kernel caches) costs more than it saves


def default_workers() -> int:
    return max(1, min(2, os.cpu_count() or 1))


def auto_workers(total_episodes: int) -> int:
    """Worker processes for a job: one per core (at most 2), or 1 for a small job."""
    return default_workers() if total_episodes >= POOL_MIN_EPISODES else 1


def evaluate(
    specs: Sequence[CellSpec],
    episodes: int = DEFAULT_EPISODES,
    workers: int | None = None,
    progress: bool = True,
    desc: str = "evaluate",
    pool=None,
) -> list[Cell]:
    """Evaluate every cell on `episodes` seeds from its `seed_base` (default the test seeds
    `eval_seeds(episodes)`); returns one Cell per spec, in order.

    `workers` processes (default: one per core, at most 2, for jobs of POOL_MIN_EPISODES or more)
    run chunks of CHUNK seeds; 1 runs in this process. An open `pool` (see `make_pool`) may be passed to reuse its workers.
    """
    from tqdm.auto import tqdm

    seeds = {base: eval_seeds(episodes, base) for base in {spec.seed_base for spec in specs}}
    chunks = [
        (i, seeds[spec.seed_base][j : j + CHUNK]) for i, spec in enumerate(specs) for j in range(0, episodes, CHUNK)
    ]
    parts: dict[int, list[tuple[int, Episodes]]] = {i: [] for i in range(len(specs))}
    workers = auto_workers(len(specs) * episodes) if workers is None else workers
    bar = tqdm(total=len(specs) * episodes, desc=desc, unit="ep", disable=not progress, dynamic_ncols=True)
    try:
        if workers <= 1 and pool is None:
            for i, chunk in chunks:
                parts[i].append((int(chunk[0]), _run_chunk(specs[i], chunk)))
                bar.update(len(chunk))
        else:
            own = pool is None
            pool = make_pool(workers) if own else pool
            try:
                futures = {pool.submit(_run_chunk, specs[i], chunk): (i, chunk) for i, chunk in chunks}
                from concurrent.futures import as_completed

                for future in as_completed(futures):
                    i, chunk = futures[future]
                    parts[i].append((int(chunk[0]), future.result()))
                    bar.update(len(chunk))
            finally:
                if own:
                    pool.shutdown(cancel_futures=True)
    finally:
        bar.close()
    cells = []
    for i, spec in enumerate(specs):
        ordered = [ep for _, ep in sorted(parts[i], key=lambda item: item[0])]
        name, planner, speed = spec.key
        cells.append(Cell(name, planner, speed, Episodes.concat(ordered)))
    return cells


def make_pool(workers: int | None = None):
    """A process pool for `evaluate` (spawned: workers import torch afresh, no forked threads)."""
    from concurrent.futures import ProcessPoolExecutor

    workers = default_workers() if workers is None else workers
    return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=_worker_init)


def cell_specs(
    scenarios: Sequence[str | Scenario],
    planners: Sequence[str | Callable],
    speeds: Sequence[int] = (1,),
    planner_kwargs: dict[str, dict] | None = None,
    seed_base: int = EVAL_SEED_BASE,
    overrides: dict | None = None,
) -> list[CellSpec]:
    """The cross product scenario x speed x planner, with each planner's options by name, every cell
    on the seeds from `seed_base`; `overrides` (scenario fields, e.g. the obstacle policy) are
    applied together with each speed, so a learned obstacle policy is checked against the speed it
    runs at. A planner's own `scenario_overrides` (a learned planner's observation layout and
    action set, `marl_nav.policies.planner.scenario_for`) apply last, to its cells only: the
    obstacles' trajectories of a seed do not depend on them, so the cells stay paired."""
    from marl_nav.policies.planner import scenario_for

    planner_kwargs = planner_kwargs or {}
    specs = []
    for scenario in scenarios:
        base = load_scenario(scenario)
        for speed in speeds:
            loaded = base.with_overrides(**({"speed": int(speed)} | (overrides or {})))
            for planner in planners:
                options = dict(planner_kwargs.get(planner_label(planner), {}))
                own = scenario_for(loaded, _cached_planner(planner, options))
                specs.append(CellSpec(own, planner, options, seed_base))
    return specs
