"""The hindsight planner's wall clock: 1000 episodes of a map on the 2-process pool (target: <= 5 min).

Plays --episodes episodes of each --scenario (obstacle speed --speed) with `hindsight`, the way
`marl-nav compare` does (`marl_nav.evaluation.evaluate`, one worker process per core, at most 2),
and, in the same run, `astar` on the same seeds as the peer: the ratio says how much the sampled
futures cost against one A* plan per step, and holds under a changing load better than the
absolute time. The load average is printed beside every figure.

    python benchmarks/hindsight_speed.py                          # map D, 1000 episodes, speed 1
    python benchmarks/hindsight_speed.py --scenarios B --speed 6
    python benchmarks/hindsight_speed.py --scenarios B --actions 5   # when the scenario allows wait
"""

from __future__ import annotations

import argparse
import os
import time

from marl_nav.evaluation import cell_specs, evaluate, make_pool
from marl_nav.scenario import load_scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", default="D", help="comma-separated maps (default D)")
    parser.add_argument("--speed", type=int, default=1)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--samples", type=int, default=64, help="hindsight's M")
    parser.add_argument("--actions", type=int, default=None, help="scenario override: robot actions (4, 5, 8, 9)")
    args = parser.parse_args()

    overrides = {"actions": args.actions} if args.actions else {}
    kwargs = {"hindsight": {"samples": args.samples}}
    pool = make_pool(args.workers)
    try:
        warm = cell_specs(["A"], ["hindsight", "astar"], planner_kwargs=kwargs)
        evaluate(warm, episodes=2 * args.workers, pool=pool, progress=False)  # workers import and compile
        for name in args.scenarios.split(","):
            scenario = load_scenario(name, **overrides)
            seconds = {}
            for planner in ("hindsight", "astar"):
                start = time.perf_counter()
                cells = evaluate(
                    cell_specs([scenario], [planner], speeds=[args.speed], planner_kwargs=kwargs),
                    episodes=args.episodes,
                    pool=pool,
                    progress=False,
                )
                seconds[planner] = time.perf_counter() - start
                ep = cells[0].episodes
                load = ", ".join(f"{v:.2f}" for v in os.getloadavg())
                print(
                    f"map {scenario.name} speed {args.speed}x {planner:9s}: {args.episodes} episodes in "
                    f"{seconds[planner]:6.1f} s on {args.workers} processes ({ep.steps.sum()} robot steps, "
                    f"success {(ep.outcome == 1).mean():.3f}); load average {load}",
                    flush=True,
                )
            print(f"map {scenario.name}: hindsight / astar wall clock = {seconds['hindsight'] / seconds['astar']:.1f}")
    finally:
        pool.shutdown()


if __name__ == "__main__":
    main()
