"""Where a sweep's tasks run: a local process pool (default) or Ray.

A *task* is one cell: a training cell (train, then evaluate) or a reference cell (a registered
planner's evaluation). Both backends run the same function, `run_task`, in a worker process, with
the same inputs, so they write the same files; only the placement differs.

- `run_local`: a pool of spawned worker processes, one per `cpus` cores of this machine. A worker
  that dies (killed, out of memory) breaks the pool: a new pool starts and every unfinished task
  runs again, resuming from its cell's last checkpoint (at most `MAX_RESTARTS` times).
- `run_ray`: one Ray task per cell, each declaring `num_cpus`; Ray retries a task whose worker
  died (`max_retries=MAX_RESTARTS`), and the retry resumes from the cell's last checkpoint. The
  output folder must be on a file system every node mounts (the driver checks each cell's record).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from marl_nav.sweep.spec import Evaluation, ReferenceCell, TrainingCell
from marl_nav.sweep.tasks import (
    CELL_RECORD,
    REFERENCE_RECORD,
    cell_folder,
    reference_folder,
    run_reference,
    run_training_cell,
)

MAX_RESTARTS = 3  # a task whose worker dies is started again at most this many times


@dataclass(frozen=True)
class Task:
    """One unit of work for a worker: a training cell or a reference cell, and the cores it uses."""

    cell: TrainingCell | ReferenceCell
    cpus: int = 1

    @property
    def name(self) -> str:
        kind = "cell" if isinstance(self.cell, TrainingCell) else "reference"
        return f"{kind} {self.cell.name}"

    def record_path(self, out: str | Path) -> Path:
        if isinstance(self.cell, TrainingCell):
            return cell_folder(out, self.cell) / CELL_RECORD
        return reference_folder(out, self.cell) / REFERENCE_RECORD


def make_tasks(cells: Sequence[TrainingCell], references: Sequence[ReferenceCell]) -> list[Task]:
    """Training cells first (they take longest), then references; a cell asks for `threads` cores."""
    return [Task(c, max(1, c.config.threads)) for c in cells] + [Task(r, 1) for r in references]


def run_task(out: str, task: Task, evaluation: Evaluation | None) -> dict:
    """The worker's entry point on every backend."""
    _quiet_libraries()
    if isinstance(task.cell, TrainingCell):
        return run_training_cell(out, task.cell, evaluation)
    return run_reference(out, task.cell, evaluation)


def _quiet_libraries() -> None:
    import logging

    logging.getLogger("torchrl").setLevel(logging.WARNING)  # its INFO lines would interleave with the bar


Done = Callable[[Task, dict], None]
Failed = Callable[[Task, BaseException], None]


# ---------------------------------------------------------------------------------------------
# local


def local_workers(tasks: Sequence[Task], workers: int | None = None) -> int:
    """Worker processes: as many as the machine's cores hold at the tasks' largest CPU request."""
    if workers is not None:
        return max(1, workers)
    cpus = max((t.cpus for t in tasks), default=1)
    return max(1, min(len(tasks), (os.cpu_count() or 1) // cpus))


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
                    record = future.result()
                except BrokenProcessPool:
                    raise
                except Exception as err:  # the task's own error: report it, run the others
                    on_failed(task, err)
                else:
                    on_done(task, record)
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
                    record = ray.get(ref)
                except ray.exceptions.RayTaskError as err:  # the task's own exception
                    on_failed(task, err.as_instanceof_cause())
                except ray.exceptions.RayError as err:  # a worker or node lost for good
                    on_failed(task, err)
                else:
                    if not task.record_path(out).is_file():
                        on_failed(task, _not_shared(out, record))
                    else:
                        on_done(task, record)
    finally:
        if started:
            ray.shutdown()


def _not_shared(out: str, record: dict) -> Exception:
    host = (record.get("attempts") or [{}])[-1].get("host", "another node")
    return RuntimeError(
        f"the cell ran on {host} but its files are not in {out}: put --out on a file system every Ray node mounts"
    )
