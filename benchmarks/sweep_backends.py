"""Wall clock of one sweep through the local backend and through Ray, on this machine.

The sweep: every preset that exists (or `--presets`) x 5 seeds x obstacle speeds 1 and 2 of short
trainings on the `train` map (`--episodes`, default 60, no snapshot selection, no end-of-run check),
each followed by a greedy evaluation of 50 episodes on map A. Each run is the command a user types,
from a fresh output folder:

    marl-nav sweep SWEEP.toml --out DIR --quiet              # local: a process pool over the cores
    marl-nav sweep SWEEP.toml --out DIR --quiet --ray auto   # Ray: starts a local Ray (one CPU per cell)

so the Ray figure includes starting Ray. Runs alternate (local, ray, local, ...) so that a change of
load hits both; the medians and their ratio are printed with the load average, and the two
backends' training logs are compared byte for byte.

    python benchmarks/sweep_backends.py               # 3 runs of each
    python benchmarks/sweep_backends.py --runs 1 --episodes 20   # a quick look
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET = 1.2  # Ray's wall clock at most this times the local backend's (issue 13)


def sweep_file(presets: list[str], episodes: int) -> str:
    return f"""
name = "bench"
[axes]
preset = {presets!r}
seed = "0-4"
speed = [1, 2]
[train]
episodes = {episodes}
select_every = 0
eval_episodes = 0
[evaluation]
planners = ["trained"]
scenarios = ["A"]
episodes = 50
"""


def run(sweep: Path, out: Path, ray: bool) -> float:
    command = [sys.executable, "-m", "marl_nav.cli", "sweep", str(sweep), "--out", str(out), "--quiet"]
    command += ["--ray", "auto"] if ray else []
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stdout}\n{done.stderr}")
    return wall


def logs(out: Path) -> dict[str, bytes]:
    return {p.parent.name: p.read_bytes() for p in sorted((out / "cells").glob("*/log.csv"))}


def main() -> None:
    from marl_nav.rl.config import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="runs of each backend (default 3)")
    parser.add_argument("--episodes", type=int, default=60, help="training episodes per cell (default 60)")
    parser.add_argument("--presets", default=",".join(list(PRESETS)[:3]), help="comma-separated (default: up to 3)")
    args = parser.parse_args()
    presets = [p for p in args.presets.split(",") if p]

    print(
        f"sweep: presets {', '.join(presets)} x seeds 0-4 x speeds 1, 2 = {10 * len(presets)} cells, "
        f"{args.episodes} episodes each; {os.cpu_count()} CPUs"
    )
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    walls: dict[str, list[float]] = {"local": [], "ray": []}
    with tempfile.TemporaryDirectory() as tmp:
        sweep = Path(tmp) / "bench.toml"
        sweep.write_text(sweep_file(presets, args.episodes))
        outs = {}
        for i in range(args.runs):
            for backend in ("local", "ray"):
                out = Path(tmp) / f"{backend}-{i}"
                walls[backend].append(run(sweep, out, ray=backend == "ray"))
                outs[backend] = out
                print(f"run {i + 1} {backend:5s} {walls[backend][-1]:7.1f} s   (load {os.getloadavg()[0]:.2f})")
        same = logs(outs["local"]) == logs(outs["ray"])
    local, ray = statistics.median(walls["local"]), statistics.median(walls["ray"])
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(
        f"median wall clock: local {local:.1f} s, ray {ray:.1f} s; ray / local = {ray / local:.2f} (target <= {TARGET})"
    )
    print(f"training logs of the two backends identical: {same}")


if __name__ == "__main__":
    main()
