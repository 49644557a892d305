"""The PettingZoo env under TorchRL: `PettingZooWrapper` rolled out by a `Collector`.

The policy is one `TensorDictSequential` over the two groups the wrapper makes, "robot" and
"obstacle"; each module reads (group, "observation") and writes (group, "action"):
- robot, `--robot greedy` (default): a scripted goal-seeking rule on the observation, as a
  `TensorDictModule`; `--robot qnet`: a Q-network, `MLP` -> `QValueModule` -> `EGreedyModule`,
  wired as a DQN learner would (untrained here, so its episodes end in collisions);
- obstacles: the scripted random walk, `RandomWalk().as_module("obstacle")`, whose action is
  the (K, k) sub-moves.
Run: `python docs/examples/torchrl_collector.py [--scenario B] [--robot qnet] [--frames 500]`.
"""

import argparse
from collections import Counter

import torch
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import Composite
from torchrl.envs import PettingZooWrapper
from torchrl.modules import MLP, EGreedyModule, QValueModule

import marl_nav
from marl_nav.core import Outcome
from marl_nav.policies import RandomWalk

# LiDAR entry of the robot observation that looks where each action goes: right +x, left -x, up +y, down -y
LIDAR_AHEAD = torch.tensor([6, 7, 4, 5])


def greedy_robot(lidar_range: int) -> TensorDictModule:
    """Toward the goal along the larger gap first, avoiding moves into an adjacent obstacle."""

    def act(obs: torch.Tensor) -> torch.Tensor:
        dx, dy = obs[..., 2] - obs[..., 0], obs[..., 3] - obs[..., 1]
        toward = torch.stack([dx > 0, dx < 0, dy > 0, dy < 0], dim=-1)
        major_x = dx.abs() >= dy.abs()
        on_major = torch.stack([major_x, major_x, ~major_x, ~major_x], dim=-1)
        rank = 2 * (~toward).long() + (~on_major).long()  # 0 best: closes the larger gap
        blocked = obs[..., LIDAR_AHEAD] <= 1.0 / lidar_range + 1e-6  # an adjacent obstacle reads 1/R
        return (rank + 4 * blocked.long()).argmin(dim=-1)

    return TensorDictModule(act, in_keys=[("robot", "observation")], out_keys=[("robot", "action")])


def q_network_robot(env: PettingZooWrapper) -> TensorDictSequential:
    """MLP -> QValueModule -> EGreedyModule on the robot group's nested keys."""
    robot_spec = env.full_action_spec["robot", "action"]
    q_net = TensorDictModule(
        MLP(in_features=8, out_features=int(robot_spec.space.n), num_cells=[64, 64]),
        in_keys=[("robot", "observation")],
        out_keys=[("robot", "action_value")],
    )
    greedy = QValueModule(
        action_value_key=("robot", "action_value"),
        out_keys=[("robot", "action"), ("robot", "action_value"), ("robot", "chosen_action_value")],
        spec=Composite(robot=env.full_action_spec["robot"]),  # its "robot" level holds the agent dim
        action_space="categorical",
    )
    explore = EGreedyModule(robot_spec, eps_init=0.3, eps_end=0.3, action_key=("robot", "action"))
    return TensorDictSequential(q_net, greedy, explore)


def make_policy(env: PettingZooWrapper, robot: str, lidar_range: int) -> TensorDictSequential:
    robot_module = greedy_robot(lidar_range) if robot == "greedy" else q_network_robot(env)
    return TensorDictSequential(robot_module, RandomWalk().as_module("obstacle"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenario", default="A")
    parser.add_argument("--robot", choices=["greedy", "qnet"], default="greedy", help="the robot group's module")
    parser.add_argument("--frames", type=int, default=500, help="total frames to collect")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    torch.manual_seed(args.seed)
    scenario = marl_nav.load_scenario(args.scenario)
    env = PettingZooWrapper(marl_nav.parallel_env(scenario))
    env.set_seed(args.seed)
    print("groups:", env.group_map)
    # the policy is stateless: it needs none of the env transforms (InitTracker) a Collector may add
    collector = Collector(
        env,
        make_policy(env, args.robot, scenario.lidar_range),
        frames_per_batch=250,
        total_frames=args.frames,
        auto_register_policy_transforms=False,
    )

    frames, outcomes = 0, Counter()
    for batch in collector:
        frames += batch.numel()
        ended = batch["next", "done"].squeeze(-1)
        for code in batch["next", "robot", "info", "outcome"][ended].flatten().tolist():
            outcomes[Outcome(int(code)).name.lower()] += 1
    collector.shutdown()

    print(f"frames collected: {frames}")
    print(f"episodes ended: {sum(outcomes.values())}")
    for name, count in sorted(outcomes.items()):
        print(f"  {name}: {count}")


if __name__ == "__main__":
    main()
