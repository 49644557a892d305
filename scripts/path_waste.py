"""Where a learned planner's steps go: moves beyond the shortest path, immediate reversals, waits.

Plays one episode per test seed (the harness's seeds 1_000_000 + i, i < N) of a `ppo` checkpoint
on one map, recording the robot's path and the walkers' cells, and prints for the successful
episodes the mean steps, the moves beyond the map's shortest path, the waits and the immediate
reversals (a move straight back to the cell before), and how far the nearest walker was from the
cell each reversal turns on (Manhattan, 6 meaning 6 or more). For the episodes that fail it prints
the cells the robot visited most, summed over them (a 2-cycle shows as two cells of about equal
counts).

    python scripts/path_waste.py runs/ppo-mz-s2 C --episodes 200
    python scripts/path_waste.py runs/ppo-w1x-s1 unseen/maze --episodes 20
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np

from marl_nav import core
from marl_nav.evaluation.cells import build_planner
from marl_nav.evaluation.episodes import run_planner_episodes
from marl_nav.evaluation.seeds import eval_seeds
from marl_nav.scenario import load_scenario, shortest_path_length


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", help="a ppo run directory or model file")
    p.add_argument("scenario", help="a shipped scenario name or a .toml path (a fixed layout)")
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--shield-depth", type=int, default=2, choices=(1, 2), help="the ppo planner's shield_depth")
    args = p.parse_args(argv)

    kwargs = {"checkpoint": args.checkpoint, "shield_depth": args.shield_depth}
    planner = build_planner("ppo", kwargs)
    scenario = load_scenario(args.scenario, **planner.scenario_overrides)  # its layout: the checkpoint's
    if scenario.generator is not None:
        raise SystemExit(
            f"{args.scenario}: a generated scenario; give a fixed layout (its shortest path is one number)"
        )
    shortest = shortest_path_length(scenario.walls, scenario.start, scenario.goal)
    eps = run_planner_episodes(scenario, planner, eval_seeds(args.episodes), record=True)

    steps, waits, reversals, near, visited = [], [], [], Counter(), Counter()
    for outcome, path, track in zip(eps.outcome, eps.paths, eps.tracks, strict=True):
        moved = np.abs(np.diff(path, axis=0)).sum(1) > 0
        if outcome != core.Outcome.SUCCESS:
            visited.update(map(tuple, path.tolist()))
            continue
        steps.append(len(path) - 1)
        waits.append(int((~moved).sum()))
        back = 0
        for t in range(2, len(path)):  # track[t] holds the walkers after step t at 1x
            if moved[t - 1] and (path[t] == path[t - 2]).all():
                back += 1
                walkers = track[(t - 1) * scenario.speed]
                walkers = walkers[walkers[:, 0] >= 0]
                gap = int(np.abs(walkers - path[t - 1]).sum(1).min()) if len(walkers) else 6
                near[min(gap, 6)] += 1
        reversals.append(back)
    outcomes = Counter(core.Outcome(int(o)).name.lower() for o in eps.outcome)
    print(f"{args.scenario}: {args.episodes} episodes, outcomes {dict(outcomes)}, shortest path {shortest}")
    if steps:
        print(
            f"successes: mean steps {np.mean(steps):.1f}, moves beyond the shortest path"
            f" {np.mean(steps) - np.mean(waits) - shortest:.1f}, waits {np.mean(waits):.2f},"
            f" immediate reversals {np.mean(reversals):.2f}"
        )
        total = sum(near.values())
        print("reversals by the nearest walker's distance:", {d: f"{n / total:.0%}" for d, n in sorted(near.items())})
    if visited:
        top = ", ".join(f"{cell} {n}" for cell, n in visited.most_common(4))
        print(f"failures: the most visited cells, visits summed over the failed episodes: {top}")


if __name__ == "__main__":
    main()
