"""Where a sweep's tasks run: a local process pool (default) or Ray.

A *task* is a unit of work for one worker: a training cell (train, then evaluate), a seed group
(training cells that differ only in their seed, trained in lockstep, then each evaluated), or a
reference cell (a registered planner's evaluation). Both backends run the same function,
`run_task`, in a worker process, with the same inputs, so they write the same files; only the
placement differs.

- `run_local`: a pool of spawned worker processes, one per `cpus` cores of this machine. A worker
  that dies (killed, out of memory) breaks the pool: a new pool starts and every unfinished task
  runs again, resuming from its cells' last checkpoints (at most `MAX_RESTARTS` times). With
  `lockstep` (the default), the cells of the lean loop (the paper protocol) that differ only in
  their seed run as seed groups (`seed_groups`): one process trains all their seeds in lockstep,
  as `marl-nav train --seeds` does.
- `run_ray`: one Ray task per cell, each declaring `num_cpus`; Ray retries a task whose worker
  died (`max_retries=MAX_RESTARTS`), and the retry resumes from the cell's last checkpoint. The
  output folder must be on a file system every node mounts (the driver checks each cell's record).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from marl_nav.sweep.spec import Evaluation, ReferenceCell, TrainingCell
from marl_nav.sweep.tasks import (
    CELL_RECORD,
    REFERENCE_RECORD,
    SeedGroup,
    cell_folder,
    reference_folder,
    run_reference,
    run_seed_group,
    run_training_cell,
)

MAX_RESTARTS = 3  # a task whose worker dies is started again at most this many times


@dataclass(frozen=True)
class Task:
    """One unit of work for a worker: a training cell, a seed group or a reference cell, and the cores it uses."""

    cell: TrainingCell | SeedGroup | ReferenceCell
    cpus: int = 1

    @property
    def members(self) -> list[TrainingCell | ReferenceCell]:
        """The cells whose records the task writes (a seed group's cells; else the cell itself)."""
        return list(self.cell.cells) if isinstance(self.cell, SeedGroup) else [self.cell]

    @property
    def name(self) -> str:
        if isinstance(self.cell, SeedGroup):
            return f"seed group {self.cell.name}"
        return member_name(self.cell)

    def record_paths(self, out: str | Path) -> list[Path]:
        return [record_path(out, cell) for cell in self.members]


def member_name(cell: TrainingCell | ReferenceCell) -> str:
    """How results and messages name a cell: "cell <name>" or "reference <name>"."""
    return f"{'cell' if isinstance(cell, TrainingCell) else 'reference'} {cell.name}"


def record_path(out: str | Path, cell: TrainingCell | ReferenceCell) -> Path:
    if isinstance(cell, TrainingCell):
        return cell_folder(out, cell) / CELL_RECORD
    return reference_folder(out, cell) / REFERENCE_RECORD


def seed_groups(cells: Sequence[TrainingCell], slots: int = 1) -> list[list[TrainingCell]]:
    """The cells in groups that can train in lockstep: lean-loop cells whose configs differ only in
    the seed share a group; any other cell is a group of one. While there are fewer groups than
    `slots` (worker processes), the largest group is split in two, so that every worker has work."""
    groups: dict[str, list[TrainingCell]] = {}
    for cell in cells:
        lockstep = cell.config.loop == "lean"
        key = json.dumps(asdict(replace(cell.config, seed=0)), sort_keys=True) if lockstep else f"cell {cell.name}"
        groups.setdefault(key, []).append(cell)
    found = list(groups.values())
    while len(found) < slots and (largest := max(found, key=len, default=[])) and len(largest) > 1:
        i, half = found.index(largest), (len(largest) + 1) // 2
        found[i : i + 1] = [largest[:half], largest[half:]]
    return found


def make_tasks(
    cells: Sequence[TrainingCell], references: Sequence[ReferenceCell], lockstep: bool = False, slots: int = 1
) -> list[Task]:
    """Training first (it takes longest), then references; a cell asks for `threads` cores. With
    `lockstep`, cells of one seed group are one task (`seed_groups` over `slots` workers)."""
    if lockstep:
        groups = seed_groups(cells, slots)
        training = [Task(g[0] if len(g) == 1 else SeedGroup(tuple(g)), max(1, g[0].config.threads)) for g in groups]
    else:
        training = [Task(c, max(1, c.config.threads)) for c in cells]
    return training + [Task(r, 1) for r in references]


def run_task(out: str, task: Task, evaluation: Evaluation | None) -> list[dict]:
    """The worker's entry point on every backend: the records of the task's cells, in order."""
    _quiet_libraries()
    if isinstance(task.cell, SeedGroup):
        return run_seed_group(out, task.cell, evaluation)
    if isinstance(task.cell, TrainingCell):
        return [run_training_cell(out, task.cell, evaluation)]
    return [run_reference(out, task.cell, evaluation)]


def _quiet_libraries() -> None:
    import logging

    # TorchRL's INFO lines would interleave with the bar; it sets its level from this variable on import
    os.environ.setdefault("RL_LOGGING_LEVEL", "WARNING")
    logging.getLogger("torchrl").setLevel(logging.WARNING)


Done = Callable[[Task, list], None]
Failed = Callable[[Task, BaseException], None]


# ---------------------------------------------------------------------------------------------
# local


def cpu_slots(cpus: int = 1) -> int:
    """Tasks of `cpus` cores each that this machine runs at once."""
    return max(1, (os.cpu_count() or 1) // max(1, cpus))


def local_workers(tasks: Sequence[Task], workers: int | None = None) -> int:
    """Worker processes: as many as the machine's cores hold at the tasks' largest CPU request."""
    if workers is not None:
        return max(1, workers)
    return max(1, min(len(tasks), cpu_slots(max((t.cpus for t in tasks), default=1))))


def run_local(out: str, tasks: Sequence[Task], evaluation, on_done: Done, on_failed: Failed, workers=None) -> None:
    """Run every task on a pool of spawned worker processes on this machine."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    from marl_nav.evaluation import make_pool

    pending = list(tasks)
    restarts = 0
    while pending:
        pool = make_pool(local_workers(pending, workers))
        try:
            futures = {pool.submit(run_task, out, task, evaluation): task for task in pending}
            for future in as_completed(futures):
                task = futures[future]
                try:
                    records = future.result()
                except BrokenProcessPool:
                    raise
                except Exception as err:  # the task's own error: report it, run the others
                    on_failed(task, err)
                else:
                    on_done(task, records)
                pending.remove(task)
        except BrokenProcessPool:
            # a worker died: the tasks still pending run again in a new pool, from their checkpoints
            restarts += 1
            if restarts > MAX_RESTARTS:
                for task in pending:
                    on_failed(
                        task, RuntimeError(f"worker processes died {restarts} times; run the sweep again to resume")
                    )
                return
        finally:
            pool.shutdown(cancel_futures=True)


# ---------------------------------------------------------------------------------------------
# Ray


def _import_ray():
    try:
        import ray
    except ImportError:
        raise ValueError('--ray: Ray is not installed; install the extra: pip install "marl-nav[ray]"') from None
    return ray


def connect_ray(address: str):
    """Join the Ray cluster at `address`, or for "auto" join the local one or start it. Returns (ray, started)."""
    ray = _import_ray()
    if ray.is_initialized():
        return ray, False
    options = {"log_to_driver": False, "configure_logging": False}
    if address == "auto":
        ray.init(include_dashboard=False, **options)  # joins a running local Ray, else starts one
    else:
        try:
            ray.init(address=address, **options)
        except ConnectionError as err:
            raise ValueError(f"--ray {address}: cannot connect to a Ray cluster there: {err}") from None
    return ray, True


def run_ray(
    out: str, tasks: Sequence[Task], evaluation, on_done: Done, on_failed: Failed, address: str = "auto"
) -> None:
    """Run every task as a Ray task (one cell each) on the cluster at `address`."""
    ray, started = connect_ray(address)
    remote = ray.remote(max_retries=MAX_RESTARTS, retry_exceptions=False)(run_task)
    try:
        refs = {
            remote.options(num_cpus=task.cpus, name=f"marl-nav sweep {task.name}").remote(out, task, evaluation): task
            for task in tasks
        }
        while refs:
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                task = refs.pop(ref)
                try:
                    records = ray.get(ref)
                except ray.exceptions.RayTaskError as err:  # the task's own exception
                    on_failed(task, err.as_instanceof_cause())
                except ray.exceptions.RayError as err:  # a worker or node lost for good
                    on_failed(task, err)
                else:
                    if not all(path.is_file() for path in task.record_paths(out)):
                        on_failed(task, _not_shared(out, records[0]))
                    else:
                        on_done(task, records)
    finally:
        if started:
            ray.shutdown()


def _not_shared(out: str, record: dict) -> Exception:
    host = (record.get("attempts") or [{}])[-1].get("host", "another node")
    return RuntimeError(
        f"the cell ran on {host} but its files are not in {out}: put --out on a file system every Ray node mounts"
    )
