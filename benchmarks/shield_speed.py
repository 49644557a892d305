"""The shield's cost per decision, against the network it guards (measured in the same run).

Times `marl_nav.policies.shield.risk_levels` (one-step and two-step) on windows of the shipped
`imitate` actor's layout (11x11, 5 actions), for one window (how a DAgger round and the
`reset`/`act` loop play) and for a batch (how `marl-nav compare` plays), at walker speeds 1 and 6,
and the peer: that actor's forward pass on the same observations. Windows are sampled from real
episodes of map C and B (the robot's own observations), so the reach search meets real walls.
Prints medians of --runs interleaved runs and the ratio shield / network; the load average beside them.

    python benchmarks/shield_speed.py
    python benchmarks/shield_speed.py --runs 7 --batch 1000
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np
import torch

from marl_nav import core
from marl_nav.policies import obstacle_policy
from marl_nav.policies.registry import make_planner
from marl_nav.policies.shield import features_risk
from marl_nav.scenario import load_scenario


def observations(planner, speed: int, n: int) -> np.ndarray:
    """n robot observations of map B at `speed`, from episodes the planner plays."""
    scenario = load_scenario("B", speed=speed, **planner.scenario_overrides)
    params, drive, rows, seed = scenario.params(), obstacle_policy(scenario.obstacle_policy), [], 0
    while len(rows) < n:
        state = scenario.initial_state([seed])
        planner.reset(scenario, state, seed)
        while len(rows) < n:
            robot_obs, obstacle_obs = core.observe(params, state)
            rows.append(robot_obs[0].astype(np.float32))
            result = core.step(params, state, planner.act_batch(robot_obs[:1]), drive(obstacle_obs, state))
            if result.outcome[0] != core.Outcome.RUNNING:
                break
        seed += 1
    return np.stack(rows)


def per_call(fn, repeats: int) -> float:
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--batch", type=int, default=1000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    planner = make_planner("imitate")
    net = planner.net
    names, n = net.layout["features"], net.layout["actions"]
    print(f"load average {os.getloadavg()[0]:.2f} (1 min) at the start")
    print("| windows | speed | network ms | shield depth 1 ms (x network) | depth 2 ms (x network) |")
    print("|---|---|---|---|---|")
    for speed in (1, 6):
        obs = torch.from_numpy(observations(planner, speed, args.batch))
        window, features = net.split(obs)
        for b, repeats in ((1, 300), (args.batch, 5)):
            w, f = window[:b], features[:b]
            times = {"net": [], 1: [], 2: []}
            for _ in range(args.runs):  # interleaved: the contenders share each run's load
                with torch.no_grad():
                    times["net"].append(per_call(lambda w=w, f=f: net(w, f), repeats))
                for depth in (1, 2):
                    times[depth].append(per_call(lambda d=depth, w=w, f=f: features_risk(w, f, names, n, d), repeats))
            med = {key: statistics.median(v) * 1e3 for key, v in times.items()}
            print(
                f"| {b} | {speed}x | {med['net']:.3f} | {med[1]:.3f} ({med[1] / med['net']:.2f}x)"
                f" | {med[2]:.3f} ({med[2] / med['net']:.2f}x) |"
            )
    print(f"load average {os.getloadavg()[0]:.2f} (1 min) at the end")


if __name__ == "__main__":
    main()
