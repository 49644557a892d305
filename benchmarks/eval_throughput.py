"""Evaluation throughput: episodes per second per planner, and the harness against its peers.

For every planner, episodes of one map are played on the frozen test seeds by:
- `harness`: what `marl-nav compare` runs in one worker: `run_episodes` (the lean core loop, or
  the batched loop for a planner with `act_batch`, i.e. the DQN);
- `run_episode` (the peer): the obvious way, `marl_nav.run_episode` on the PettingZoo env, one
  episode at a time with the planner's `act`.
Both play the same seeds, so they do the same planning work; the ratio is the harness's gain.
Runs are interleaved (a change of machine load hits both) and the median of --runs is reported.
A last line measures the 2-process pool against 1 process on A* and DWA cells.

    python benchmarks/eval_throughput.py                   # 3 runs, 200 episodes each, map C
    python benchmarks/eval_throughput.py --runs 1 --episodes 50
"""

from __future__ import annotations

import argparse
import statistics
import time

from marl_nav import parallel_env, run_episode
from marl_nav.evaluation import CHUNK, build_planner, cell_specs, eval_seeds, evaluate, make_pool, run_episodes
from marl_nav.policies.registry import PLANNERS
from marl_nav.scenario import load_scenario


def harness(scenario, planner, seeds) -> int:
    return int(run_episodes(scenario, planner, seeds).steps.sum())


def peer(scenario, planner, seeds) -> int:
    env = parallel_env(scenario)
    return sum(run_episode(env, planner, int(seed)).steps for seed in seeds)


def timed(fn, *args) -> tuple[float, int]:
    start = time.perf_counter()
    steps = fn(*args)
    return time.perf_counter() - start, steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="C")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--planners", default=",".join(p for p in ("dqn", "dwa", "astar", "oracle") if p in PLANNERS))
    parser.add_argument("--checkpoint", default=None, help="dqn checkpoint (default: the shipped one)")
    args = parser.parse_args()

    scenario = load_scenario(args.scenario)
    seeds = eval_seeds(args.episodes)
    print(f"map {scenario.name}, {args.episodes} episodes per run, median of {args.runs} runs, 1 process")
    print(f"{'planner':8s} {'harness ep/s':>13s} {'run_episode ep/s':>17s} {'ratio':>6s} {'steps/ep':>9s}")
    for name in args.planners.split(","):
        planner = build_planner(name, {"checkpoint": args.checkpoint} if name == "dqn" and args.checkpoint else None)
        harness(scenario, planner, seeds[:5])  # warm up: numba kernels, torch
        ours, theirs = [], []
        for _ in range(args.runs):
            dt, steps = timed(harness, scenario, planner, seeds)
            ours.append(args.episodes / dt)
            dt, peer_steps = timed(peer, scenario, planner, seeds)
            theirs.append(args.episodes / dt)
            assert peer_steps == steps, f"{name}: the two loops played different episodes"
        a, b = statistics.median(ours), statistics.median(theirs)
        print(f"{name:8s} {a:13.1f} {b:17.1f} {a / b:6.2f} {steps / args.episodes:9.1f}")

    # the pool: the same cells in 1 process and on an open 2-process pool (spawned once, as
    # `marl-nav reproduce` does; its start-up is reported apart)
    specs = cell_specs([scenario], [n for n in ("astar", "dwa") if n in PLANNERS], speeds=[1, 2])
    n = 2 * args.episodes
    start = time.perf_counter()
    pool = make_pool(2)
    evaluate(specs[:1], episodes=CHUNK * 2, pool=pool, progress=False)  # both workers import and compile
    spawn = time.perf_counter() - start
    times = {1: [], 2: []}
    try:
        for _ in range(args.runs):
            for workers in (1, 2):
                start = time.perf_counter()
                evaluate(specs, episodes=n, workers=1, pool=pool if workers == 2 else None, progress=False)
                times[workers].append(time.perf_counter() - start)
    finally:
        pool.shutdown()
    one, two = (statistics.median(times[w]) for w in (1, 2))
    print(
        f"pool: {len(specs)} cells x {n} episodes: 1 process {one:.2f} s, 2 processes {two:.2f} s, "
        f"speed-up {one / two:.2f} (pool start-up {spawn:.1f} s, paid once per command)"
    )


if __name__ == "__main__":
    main()
