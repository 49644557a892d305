"""The backends on a tiny sweep of one seed group: the local backend trains the group in lockstep and
writes what `marl-nav train --seeds` writes, Ray (one cell per task) writes the same, a killed worker
or a killed sweep loses only its cells' progress since their last checkpoint, and a re-run skips
finished cells."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from marl_nav import cli
from marl_nav.sweep import load_sweep, parse_sweep, run_sweep, summary
from marl_nav.sweep.backends import make_tasks, seed_groups
from marl_nav.sweep.tasks import ATTEMPTS, CELL_RECORD, SeedGroup, cell_folder, run_seed_group
from tests.sweep.conftest import EXAMPLES, TINY

RUN_FILES = ("config.json", "log.csv", "model.pt")


def results(out: Path, sweep) -> dict[str, object]:
    """What must not depend on the backend: every cell's config, log and weights, every evaluation's
    outcomes (planning time, a wall-clock figure, left out)."""
    found = {}
    for folder in sorted([*(out / "cells").iterdir(), *(out / "references").iterdir()]):
        for name in RUN_FILES:
            if (folder / name).is_file():
                found[f"{folder.name}/{name}"] = (folder / name).read_bytes()
        evaluation = json.loads((folder / "evaluation.json").read_text())
        for cell in evaluation["cells"]:
            cell.pop("plan_ms_per_step")
        found[f"{folder.name}/evaluation"] = (evaluation["cells"], evaluation["episodes"])
    assert len(found) == (len(RUN_FILES) + 1) * len(sweep.cells) + len(sweep.references)
    return found


def attempts(out: Path, cell) -> list[dict]:
    return json.loads((cell_folder(out, cell) / ATTEMPTS).read_text())["attempts"]


def kill_after_first_checkpoint(out: Path, cell, kill) -> threading.Thread:
    """In the background: once the cell has a checkpoint but no record, `kill(pid of its worker)`."""
    folder = cell_folder(out, cell)

    def watch():
        # generous: on a loaded machine Ray's workers take long to start, and a watcher that gave
        # up first would leave the kill untested (one attempt instead of two)
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            if (folder / CELL_RECORD).is_file():
                return  # the cell ended before its checkpoint was seen: nothing left to kill
            if (folder / "checkpoint.pt").is_file():
                kill(attempts(out, cell)[-1]["pid"])
                return
            time.sleep(0.01)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


@pytest.fixture(scope="module", autouse=True)
def no_summary_figures():
    """summary.md's figures are tested in test_summary.py; here they would cost seconds per sweep."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(summary, "_figures", lambda *args: [])
        yield


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The tiny sweep on the local backend with one worker, so its 3 seeds are one lockstep task:
    `marl-nav sweep` killed as a whole (the driver and its worker) once the first cell has a
    checkpoint, then run again to the end. Returns (out, the killed driver's exit code)."""
    root = tmp_path_factory.mktemp("local")
    sweep_file = root / "tiny.toml"
    sweep_file.write_text(TINY.replace('"strip.toml"', json.dumps(str(EXAMPLES / "strip.toml"))))
    sweep = load_sweep(sweep_file)
    out = root / "out"
    command = [sys.executable, "-m", "marl_nav.cli", "sweep", str(sweep_file), "--out", str(out), "--workers", "1"]
    driver = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    killer = kill_after_first_checkpoint(out, sweep.cells[0], lambda pid: os.killpg(driver.pid, signal.SIGKILL))
    killer.join(timeout=600)
    driver.wait(timeout=30)
    again = run_sweep(sweep, out, workers=1, progress=False)
    assert not again.failed and len(again.ran) == 4, again
    return out, driver.returncode


def test_seed_groups_are_the_lean_cells_that_differ_only_in_their_seed(tiny_sweep):
    sweep = parse_sweep('[axes]\npreset = ["paper", "improved"]\nseed = "0-2"\nspeed = [1, 2]\n[train]\nepisodes = 5')
    groups = [[c.name for c in g] for g in seed_groups(sweep.cells, slots=1)]
    assert [g for g in groups if len(g) > 1] == [[f"preset-paper_seed-{s}_speed-{k}" for s in range(3)] for k in (1, 2)]
    assert len(groups) == 2 + 6  # the improved preset trains with the Collector loop: one cell per task
    # fewer groups than worker slots: the largest is split, so that every worker has a share
    one = [c for c in sweep.cells if c.axes["preset"] == "paper" and c.axes["speed"] == 1]
    assert [len(g) for g in seed_groups(one, slots=2)] == [2, 1]
    tasks = make_tasks(tiny_sweep.cells, tiny_sweep.references, lockstep=True)
    assert isinstance(tasks[0].cell, SeedGroup) and tasks[0].members == tiny_sweep.cells and len(tasks) == 2
    assert len(make_tasks(tiny_sweep.cells, tiny_sweep.references)) == 4  # without lockstep (Ray): a task per cell


def test_a_killed_sweep_resumes_its_seed_group_lane_by_lane(local, tiny_sweep):
    out, killed = local
    assert killed == -signal.SIGKILL
    # two starts of the group, each one process for the 3 lanes; the second from the lanes'
    # checkpoints (every lane is checkpointed at the same env step, but a kill may fall between two
    # lanes' writes: such a lane starts afresh, in a lockstep group of its own)
    starts = [attempts(out, cell) for cell in tiny_sweep.cells]
    assert all(len(s) == 2 and s[0]["start_episode"] == 0 for s in starts), starts
    for attempt in (0, 1):
        assert len({s[attempt]["pid"] for s in starts}) == 1
    assert starts[0][1]["start_episode"] > 0


def test_the_local_backend_writes_what_the_lockstep_trainer_writes(local, tiny_sweep, tmp_path):
    """The sweep's cells, trained in lockstep through a kill and a resume, equal an uninterrupted
    `marl-nav train --preset paper --seeds 0-2`, byte for byte."""
    out, _ = local
    cfg = tiny_sweep.cells[0].config
    flags = ["--scenario", cfg.scenario, "--max-steps", "12", "--episodes", "150", "--eps-decay", "0.9"]
    flags += ["--checkpoint-every", "10", "--select-every", "0", "--eval-episodes", "0", "--no-compile", "--no-figures"]
    assert (
        cli.main(["train", "--preset", "paper", "--seeds", "0-2", "--out", str(tmp_path), "--no-progress", *flags]) == 0
    )
    for cell in tiny_sweep.cells:
        for name in RUN_FILES:
            trainer = (tmp_path / f"seed-{cell.config.seed}" / name).read_bytes()
            assert (cell_folder(out, cell) / name).read_bytes() == trainer, (cell.name, name)


def test_a_sweeps_logger_reaches_every_lane_so_tensorboard_shows_the_runs_side_by_side(tmp_path):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_multiplexer import EventMultiplexer

    text = TINY.replace("episodes = 150", "episodes = 12").replace("[train]\n", '[train]\nlogger = "tensorboard"\n')
    sweep = parse_sweep(text, base=EXAMPLES)
    run_seed_group(str(tmp_path), SeedGroup(tuple(sweep.cells)), None)  # in this process: seconds
    runs = EventMultiplexer().AddRunsFromDirectory(str(tmp_path / "cells")).Reload().Runs()
    assert sorted(runs) == [f"seed-{s}/logs/seed-{s}" for s in range(3)]  # `tensorboard --logdir DIR/cells`
    assert all({"train/return", "train/success_100"} <= set(tags["scalars"]) for tags in runs.values())


def test_a_rerun_skips_the_finished_cells(local, tiny_sweep):
    out, _ = local
    before = results(out, tiny_sweep)
    result = run_sweep(tiny_sweep, out, progress=False)
    assert result.ran == [] and len(result.skipped) == 4
    assert results(out, tiny_sweep) == before
    text = (out / "summary.md").read_text()
    assert "cells finished: 3 of 3 trainings, 1 of 1 references" in text
    assert not (cell_folder(out, tiny_sweep.cells[0]) / "fig3_rewards.png").exists()  # figures = false


@pytest.fixture(scope="module")
def ray_cluster():
    """One local Ray for the module, of one CPU: its tasks run one after another in one worker
    process (and its replacement), so the test starts as few processes as it can."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ray_gives_the_local_results_even_when_a_worker_is_killed(ray_cluster, local, tiny_sweep, tmp_path):
    out, _ = local
    victim = tiny_sweep.cells[0]
    killer = kill_after_first_checkpoint(tmp_path, victim, lambda pid: os.kill(pid, signal.SIGKILL))
    result = run_sweep(tiny_sweep, tmp_path, backend="ray", progress=False)
    killer.join(timeout=1)
    assert not result.failed, result.failed
    # a task per cell (Ray) writes what a lane of the lockstep group (local) writes
    assert results(tmp_path, tiny_sweep) == results(out, tiny_sweep)
    # Ray retried the task in another worker, which resumed from the checkpoint
    first, second = attempts(tmp_path, victim)
    assert first["pid"] != second["pid"]
    assert second["start_episode"] > 0 and second["start_episode"] % victim.config.checkpoint_every == 0
    assert [a["start_episode"] for a in attempts(tmp_path, tiny_sweep.cells[1])] == [0]
