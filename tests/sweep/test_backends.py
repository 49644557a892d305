"""The backends on a tiny sweep: local and Ray write the same results, a killed worker or a killed
sweep loses only its cells' progress since their last checkpoint, and a re-run skips finished cells."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from marl_nav.sweep import load_sweep, run_sweep
from marl_nav.sweep.tasks import ATTEMPTS, CELL_RECORD, cell_folder
from tests.sweep.conftest import EXAMPLES, TINY

ray = pytest.importorskip("ray")


def results(out: Path, sweep) -> dict[str, object]:
    """What must not depend on the backend: every cell's log and weights, every evaluation's outcomes
    (planning time, a wall-clock figure, left out)."""
    found = {}
    for folder in sorted([*(out / "cells").iterdir(), *(out / "references").iterdir()]):
        for name in ("log.csv", "model.pt"):
            if (folder / name).is_file():
                found[f"{folder.name}/{name}"] = (folder / name).read_bytes()
        evaluation = json.loads((folder / "evaluation.json").read_text())
        for cell in evaluation["cells"]:
            cell.pop("plan_ms_per_step")
        found[f"{folder.name}/evaluation"] = (evaluation["cells"], evaluation["episodes"])
    assert len(found) == 3 * len(sweep.cells) + len(sweep.references)
    return found


def attempts(out: Path, cell) -> list[dict]:
    return json.loads((cell_folder(out, cell) / ATTEMPTS).read_text())["attempts"]


def kill_after_first_checkpoint(out: Path, cell, kill) -> threading.Thread:
    """In the background: once the cell has a checkpoint but no record, `kill(pid of its worker)`."""
    folder = cell_folder(out, cell)

    def watch():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (folder / "checkpoint.pt").is_file() and not (folder / CELL_RECORD).is_file():
                kill(attempts(out, cell)[-1]["pid"])
                return
            time.sleep(0.02)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.fixture(scope="module")
def local(tmp_path_factory, tiny_sweep):
    out = tmp_path_factory.mktemp("local")
    result = run_sweep(tiny_sweep, out, progress=False)
    assert not result.failed and len(result.ran) == 3
    return out, results(out, tiny_sweep)


@pytest.fixture(scope="module")
def ray_cluster():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_a_rerun_skips_the_finished_cells(local, tiny_sweep):
    out, before = local
    result = run_sweep(tiny_sweep, out, progress=False)
    assert result.ran == [] and len(result.skipped) == 3
    assert results(out, tiny_sweep) == before
    summary = (out / "summary.md").read_text()
    assert "cells finished: 2 of 2 trainings, 1 of 1 references" in summary


def test_ray_gives_the_local_results_even_when_a_worker_is_killed(ray_cluster, local, tiny_sweep, tmp_path):
    _, expected = local
    victim = tiny_sweep.cells[0]
    killer = kill_after_first_checkpoint(tmp_path, victim, lambda pid: os.kill(pid, signal.SIGKILL))
    result = run_sweep(tiny_sweep, tmp_path, backend="ray", progress=False)
    killer.join(timeout=1)
    assert not result.failed, result.failed
    assert results(tmp_path, tiny_sweep) == expected
    # Ray retried the task in another worker, which resumed from the checkpoint
    first, second = attempts(tmp_path, victim)
    assert first["pid"] != second["pid"]
    assert second["start_episode"] > 0 and second["start_episode"] % victim.config.checkpoint_every == 0
    assert [a["start_episode"] for a in attempts(tmp_path, tiny_sweep.cells[1])] == [0]


def test_a_killed_sweep_resumes_where_its_cells_checkpointed(local, tiny_sweep, tmp_path):
    _, expected = local
    sweep_file = tmp_path / "tiny.toml"
    sweep_file.write_text(TINY.replace('"strip.toml"', json.dumps(str(EXAMPLES / "strip.toml"))))
    out = tmp_path / "out"
    command = [sys.executable, "-m", "marl_nav.cli", "sweep", str(sweep_file), "--out", str(out), "--workers", "1"]
    driver = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    victim = tiny_sweep.cells[0]
    # the whole sweep at once: the driver and its pool workers
    killer = kill_after_first_checkpoint(out, victim, lambda pid: os.killpg(driver.pid, signal.SIGKILL))
    killer.join(timeout=150)
    driver.wait(timeout=30)
    assert driver.returncode == -signal.SIGKILL
    assert not (cell_folder(out, victim) / CELL_RECORD).is_file()

    again = run_sweep(load_sweep(sweep_file), out, workers=1, progress=False)
    assert not again.failed and len(again.ran) == 3, again
    assert results(out, tiny_sweep) == expected
    starts = [a["start_episode"] for a in attempts(out, victim)]
    assert len(starts) == 2 and starts[0] == 0 and starts[1] > 0
