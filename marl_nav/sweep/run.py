"""Running a sweep: skip the finished cells, run the others on a backend, write the summary."""

from __future__ import annotations

import traceback
from dataclasses import dataclass, field
from pathlib import Path

from marl_nav.files import atomic_write_text
from marl_nav.sweep.backends import Task, cpu_slots, make_tasks, member_name, record_path, run_local, run_ray
from marl_nav.sweep.spec import ReferenceCell, Sweep, TrainingCell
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


def is_finished(out: Path, cell: TrainingCell | ReferenceCell, sweep: Sweep) -> bool:
    if isinstance(cell, TrainingCell):
        identity = cell_identity(cell, sweep.evaluation)
    else:
        identity = reference_identity(cell, sweep.evaluation)
    path = record_path(out, cell)
    return finished(path.parent, path.name, identity) is not None


def run_sweep(
    sweep: Sweep,
    out: str | Path,
    backend: str = "local",
    address: str = "auto",
    workers: int | None = None,
    progress: bool = True,
    command: str = "",
    lockstep: bool = True,
) -> SweepResult:
    """Run every unfinished cell of `sweep` into `out`, then write `out/summary.md` and the figures.

    On the local backend with `lockstep`, cells of the lean loop that differ only in their seed
    train as seed groups, one lockstep process each (`backends.seed_groups`); on Ray, and without
    `lockstep`, every cell is a task of its own. Either way each cell writes the same files.
    """
    from tqdm.auto import tqdm

    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}; allowed: {', '.join(BACKENDS)}")
    out = Path(out).resolve()  # workers may start in another directory
    out.mkdir(parents=True, exist_ok=True)
    if Path(sweep.source).is_file():
        atomic_write_text(out / "sweep.toml", Path(sweep.source).read_text(encoding="utf-8-sig"))
    result = SweepResult(out)
    cells, references = [], []
    for cell in [*sweep.cells, *sweep.references]:
        if is_finished(out, cell, sweep):
            result.skipped.append(member_name(cell))
        else:
            (cells if isinstance(cell, TrainingCell) else references).append(cell)
    lockstep = lockstep and backend == "local"
    slots = workers or cpu_slots(max((c.config.threads for c in cells), default=1))
    todo = make_tasks(cells, references, lockstep=lockstep, slots=slots)

    bar = tqdm(
        total=len(sweep.cells) + len(sweep.references),
        initial=len(result.skipped),
        desc=f"sweep {sweep.name}",
        unit="cell",
        disable=not progress,
    )

    def on_done(task: Task, records: list[dict]) -> None:
        for cell in task.members:
            record_path(out, cell).with_name("error.txt").unlink(missing_ok=True)
            result.ran.append(member_name(cell))
        bar.update(len(task.members))
        bar.set_postfix_str(f"{task.name} done" + (f", {len(result.failed)} failed" if result.failed else ""))

    def on_failed(task: Task, err: BaseException) -> None:
        message = f"{type(err).__name__}: {(str(err).strip().splitlines() or [''])[0]}"
        for cell in task.members:
            result.failed[member_name(cell)] = message
            folder = record_path(out, cell).parent
            folder.mkdir(parents=True, exist_ok=True)
            atomic_write_text(folder / "error.txt", "".join(traceback.format_exception(err)))
        bar.update(len(task.members))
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
