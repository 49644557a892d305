"""At which walker speeds a learned planner gains from the play-time look-ahead, on held-out episodes.

Plays a `ppo` checkpoint as trained and under the two-step look-ahead (`shield=True,
shield_depth=2`) on its training task (`factories.make_scenario` of the run's config.json: its
layouts, start and goal, walker count, world options) at each speed k, on the frozen validation seeds (2_000_000 + i, i < N: never
the harness's test seeds), and prints the success of both and the `shield_max_speed` they
suggest: the largest k such that the look-ahead is at least as good at every speed up to k.

    python scripts/shield_speed_validation.py policies/checkpoints/ppo-speed --episodes 1000
"""

from __future__ import annotations

import argparse

import numpy as np

from marl_nav.core import Outcome
from marl_nav.evaluation import run_episodes
from marl_nav.evaluation.seeds import validation_seeds
from marl_nav.policies.ppo import PPOPlanner
from marl_nav.policies.robust import CONFIG, run_folder
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.factories import make_scenario


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", help="a ppo run folder or model file")
    p.add_argument("--episodes", type=int, default=1000, help="validation episodes per speed and setting")
    p.add_argument("--speeds", type=int, nargs="+", default=[1, 2, 3, 4, 5, 6])
    args = p.parse_args(argv)
    task = make_scenario(TrainConfig.load(run_folder(args.checkpoint) / CONFIG))  # the run's training task
    seeds = validation_seeds(args.episodes)
    players = {"as trained": PPOPlanner(args.checkpoint), "look-ahead": PPOPlanner(args.checkpoint, True, 2)}
    rows = []
    for k in args.speeds:
        scenario = task.with_overrides(speed=k)  # a fixed k (its speed weights, if any, no longer apply)
        rate = {
            name: float(np.mean(run_episodes(scenario, pl, seeds).outcome == Outcome.SUCCESS))
            for name, pl in players.items()
        }
        rows.append((k, rate["as trained"], rate["look-ahead"]))
        print(
            f"k = {k}: as trained {100 * rate['as trained']:.1f} %, look-ahead {100 * rate['look-ahead']:.1f} %",
            flush=True,
        )
    suggested = 0
    for k, trained, ahead in sorted(rows):
        if ahead < trained:
            break
        suggested = k
    print(f"shield_max_speed suggested by {args.episodes} validation episodes per speed: {suggested}")


if __name__ == "__main__":
    main()
