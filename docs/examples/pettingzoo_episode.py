"""A scripted episode through the PettingZoo API: every agent acts, the robot by a greedy rule.

The robot steps toward the goal along the axis with the larger gap, sidestepping when its
LiDAR reads an obstacle in the adjacent cell; each obstacle agent gets its sub-moves from
`marl_nav.policies.RandomWalk` applied to its own observation (what the scenario would do if its action
were left out). Run: `python docs/examples/pettingzoo_episode.py [--scenario B] [--seed 3]`.
"""

import argparse

import numpy as np

import marl_nav
from marl_nav.core import Action
from marl_nav.policies import RandomWalk

# the robot's observation (paper eq. 1): x/W, y/H, goal x/W, goal y/H, LiDAR front (+y), back (-y), right (+x), left (-x)
LIDAR_OF_ACTION = {Action.UP: 4, Action.DOWN: 5, Action.RIGHT: 6, Action.LEFT: 7}


def greedy_robot(obs: np.ndarray, lidar_range: int) -> int:
    """Toward the goal, preferring moves whose adjacent cell the LiDAR reads as free."""
    dx, dy = obs[2] - obs[0], obs[3] - obs[1]
    along_x = [Action.RIGHT if dx > 0 else Action.LEFT]
    along_y = [Action.UP if dy > 0 else Action.DOWN]
    preferred = along_x + along_y if abs(dx) >= abs(dy) else along_y + along_x
    # the remaining moves as a last resort, so a blocked robot still tries something
    candidates = preferred + [a for a in Action if a not in preferred]
    adjacent_blocked = 1.0 / lidar_range + 1e-6  # an occupied neighbouring cell reads 1/R (float32)
    for action in candidates:
        if obs[LIDAR_OF_ACTION[action]] > adjacent_blocked:
            return int(action)
    return int(candidates[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="A")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    env = marl_nav.parallel_env(args.scenario, render_mode="ansi")
    walk = RandomWalk()
    observations, infos = env.reset(seed=args.seed)
    print(f"scenario {env.scenario.name}: {env.scenario.description}")
    print(f"agents: {', '.join(env.agents)}")
    print(env.render())

    episode_return = 0.0
    while env.agents:  # every agent ends together; `agents` is empty afterwards
        actions = {"robot": greedy_robot(observations["robot"], env.scenario.lidar_range)}
        for name in env.obstacle_names:
            actions[name] = walk(observations[name][None, None])[0, 0]  # (k,) sub-moves
        observations, rewards, terminations, truncations, infos = env.step(actions)
        episode_return += rewards["robot"]

    outcome = infos["robot"]["outcome"]
    print(env.render())
    print(f"outcome {outcome.name.lower()} after {infos['robot']['t']} steps, robot return {episode_return:.1f}")


if __name__ == "__main__":
    main()
