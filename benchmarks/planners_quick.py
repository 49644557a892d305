"""Quick numbers for the robot planners: success, steps and speed on A-D through `run_episode`.

Every planner plays the same seeds on the same PettingZoo env, so the numbers are paired. Speed is
the median over `--repeats` timed passes of episodes per second and planner decisions (robot
steps) per second; the random planner's episodes are short (it soon walks off the grid), so
steps/s is the fairer comparison between planners.

    python benchmarks/planners_quick.py                       # A-D, speed 1, seeds 10000..10099
    python benchmarks/planners_quick.py --speed 3 --episodes 20 --planners astar "dwa:heading=geodesic"

A planner is a registered name, optionally with settings: `name:key=value,key=value`.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import marl_nav
from marl_nav.policies.oracle import solve_all
from marl_nav.policies.registry import make_planner


def parse_planner(spec: str) -> tuple[str, dict]:
    """`dwa:beta=0.3,heading=geodesic` -> ("dwa", {"beta": 0.3, "heading": "geodesic"})."""
    name, _, rest = spec.partition(":")
    kwargs = {}
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"planner spec {spec!r}: setting {item!r} must be key=value")
        for cast in (int, float):
            try:
                value = cast(value)
                break
            except ValueError:
                pass
        else:
            value = {"true": True, "false": False}.get(value.lower(), value)
        kwargs[key] = value
    return name, kwargs


def play(env, planner, seeds) -> tuple[list, float]:
    start = time.perf_counter()
    episodes = [marl_nav.run_episode(env, planner, seed) for seed in seeds]
    return episodes, time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", nargs="+", default=["A", "B", "C", "D"], help="scenario names or paths")
    parser.add_argument("--planners", nargs="+", default=["astar", "dwa", "oracle", "random"], help="name[:k=v,...]")
    parser.add_argument("--speed", type=int, default=1, help="obstacle sub-moves per robot step")
    parser.add_argument("--seed", type=int, default=10_000, help="first seed")
    parser.add_argument("--episodes", type=int, default=100, help="episodes per scenario and planner")
    parser.add_argument("--repeats", type=int, default=3, help="timed passes; the median is reported")
    args = parser.parse_args(argv)
    seeds = list(range(args.seed, args.seed + args.episodes))
    print(
        f"seeds {seeds[0]}..{seeds[-1]}, speed {args.speed}x, median of {args.repeats} timed passes\n"
        f"{'scenario':<9}{'planner':<26}{'success':>8}{'collision':>10}{'timeout':>8}{'mean steps':>11}"
    )
    speed = {spec: ([], []) for spec in args.planners}  # per planner: pass times, step counts
    for name in args.scenarios:
        env = marl_nav.parallel_env(name, speed=args.speed)
        for spec in args.planners:
            planner_name, kwargs = parse_planner(spec)
            planner = make_planner(planner_name, **kwargs)
            play(env, planner, seeds[:1])  # load the compiled kernels outside the timing
            times = []
            for _ in range(args.repeats):
                episodes, seconds = play(env, planner, seeds)
                times.append(seconds)
            outcomes = [e.outcome for e in episodes]
            steps = [e.steps for e in episodes if e.outcome == "success"]
            n = len(episodes)
            mean_steps = f"{np.mean(steps):.2f}" if steps else "-"
            print(
                f"{name:<9}{spec:<26}{outcomes.count('success') / n:>8.2f}"
                f"{sum(o.startswith('collision') for o in outcomes) / n:>10.2f}"
                f"{outcomes.count('timeout') / n:>8.2f}{mean_steps:>11}"
            )
            speed[spec][0].append(statistics.median(times))
            speed[spec][1].append(sum(e.steps for e in episodes))
    print(f"\n{'planner':<26}{'episodes/s':>11}{'steps/s':>10}   (all scenarios, median pass)")
    for spec, (times, steps) in speed.items():
        total = sum(times)
        print(f"{spec:<26}{len(args.scenarios) * len(seeds) / total:>11.1f}{sum(steps) / total:>10.0f}")
    # the oracle's own batched entry point (what an evaluation can call instead of replaying)
    times = []
    for name in args.scenarios:
        scenario = marl_nav.load_scenario(name, speed=args.speed)
        solve_all(scenario, seeds[:1])  # compile and warm up outside the timing
        runs = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            solve_all(scenario, seeds)
            runs.append(time.perf_counter() - start)
        times.append(statistics.median(runs))
    print(f"{'oracle solve_all (batch)':<26}{len(args.scenarios) * len(seeds) / sum(times):>11.1f}")


if __name__ == "__main__":
    main()
