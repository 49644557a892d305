"""Running a sweep: skip the finished cells, run the others on a backend, write the summary."""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path

from marl_nav.files import atomic_write_text
from marl_nav.sweep.backends import Task, make_tasks, run_local, run_ray
from marl_nav.sweep.spec import Sweep, TrainingCell
from marl_nav.sweep.summary import write_summary
from marl_nav.sweep.tasks import cell_identity, finished, reference_identity

BACKENDS = ("local", "ray")


@dataclass
class SweepResult:
    out: Path
    ran: list[str] = field(default_factory=list)  # tasks run now
    skipped: list[str] = field(default_factory=list)  # tasks finished by an earlier run
    failed: dict[str, str] = field(default_factory=dict)  # task -> one-line error
    written: list[Path] = field(default_factory=list)  # summary.md, aggregates.json, figures


def is_finished(out: Path, task: Task, sweep: Sweep) -> bool:
    cell = task.cell
    if isinstance(cell, TrainingCell):
        identity = cell_identity(cell, sweep.evaluation)
    else:
        identity = reference_identity(cell, sweep.evaluation)
    return finished(task.record_path(out).parent, task.record_path(out).name, identity) is not None


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    backend: str = "local",
    address: str = "auto",
    workers: int | None = None,
    progress: bool = True,
    command: str = "",
) -> SweepResult:
    """Run every unfinished cell of `sweep` into `out`, then write `out/summary.md` and the figures."""
    from tqdm.auto import tqdm

    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    out = Path(out).resolve()  # workers may start in another directory
    out.mkdir(parents=True, exist_ok=True)
    if Path(sweep.source).is_file():
        atomic_write_text(out / "sweep.toml", Path(sweep.source).read_text(encoding="utf-8-sig"))
    tasks = make_tasks(sweep.cells, sweep.references)
    result = SweepResult(out)
    todo = []
    for task in tasks:
        (result.skipped if is_finished(out, task, sweep) else todo).append(task)
    result.skipped = [t.name for t in result.skipped]

    bar = tqdm(
        total=len(tasks), initial=len(result.skipped), desc=f"sweep {sweep.name}", unit="cell", disable=not progress
    )

    def on_done(task: Task, record: dict) -> None:
        task.record_path(out).with_name("error.txt").unlink(missing_ok=True)
        result.ran.append(task.name)
        bar.update(1)
        bar.set_postfix_str(f"{task.name} done" + (f", {len(result.failed)} failed" if result.failed else ""))

    def on_failed(task: Task, err: BaseException) -> None:
        message = f"{type(err).__name__}: {(str(err).strip().splitlines() or [''])[0]}"
        result.failed[task.name] = message
        folder = task.record_path(out).parent
        folder.mkdir(parents=True, exist_ok=True)
        atomic_write_text(folder / "error.txt", "".join(traceback.format_exception(err)))
        bar.update(1)
        bar.set_postfix_str(f"{len(result.failed)} failed")

    try:
        if todo:
            if backend == "ray":
                run_ray(str(out), todo, sweep.evaluation, on_done, on_failed, address=address)
            else:
                run_local(str(out), todo, sweep.evaluation, on_done, on_failed, workers=workers)
    finally:
        bar.close()
    result.written = write_summary(out, sweep, result.failed, command)
    return result
