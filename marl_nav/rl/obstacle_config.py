"""Every hyper-parameter of an obstacle-training run, in one documented dataclass.

`ObstacleConfig` is to `marl-nav train-obstacles` what `TrainConfig` is to `marl-nav train`: its
fields generate the command's flags (each flag's help is the field's `help`), and a run saves it
as config.json beside its checkpoints. The defaults are MAPPO (docs/obstacles.md): one actor MLP
shared by the K obstacles, a centralized critic, TorchRL's `ClipPPOLoss` with GAE.
"""

from __future__ import annotations

from dataclasses import dataclass

from marl_nav.rl.config import LOGGERS, JsonConfig, _param

CRITICS = ("central", "local")


@dataclass(frozen=True)
class ObstacleConfig(JsonConfig):
    """Hyper-parameters of one obstacle-training run (defaults: MAPPO, the adversary on B)."""

    scenario: str = _param("B", "scenario the obstacles learn on: a shipped name or a TOML path")
    objective: str = _param("adversary", "what the obstacles learn for: a name from marl_nav.objectives.OBJECTIVES")
    robot: str = _param("dqn", "the frozen robot under test: a registered planner (dqn, astar, dwa, random, ...)")
    robot_checkpoint: str = _param(
        "", "the robot planner's checkpoint (dqn and other learned planners; '': its default)"
    )
    speed: int = _param(
        0, "obstacle speed k, sub-moves per robot step (0: the scenario's); a policy is trained for one k"
    )
    max_steps: int = _param(200, "step limit of an episode (the paper's 200)")
    seed: int = _param(0, "seeds torch, numpy and the envs: the same seed gives the same run")
    frames: int = _param(2_000_000, "env steps to train for, over all envs (each env step is K obstacle decisions)")
    num_envs: int = _param(128, "parallel environments of the batched ObstacleEnv")
    rollout_steps: int = _param(64, "steps of every env per collected batch (a batch is num_envs x rollout_steps)")
    epochs: int = _param(4, "passes of PPO over each batch")
    minibatch_size: int = _param(1024, "env steps per gradient step (each holds K obstacle decisions)")
    lr: float = _param(3e-4, "Adam learning rate of actor and critic")
    gamma: float = _param(0.99, "discount factor")
    gae_lambda: float = _param(0.95, "GAE lambda")
    clip_epsilon: float = _param(0.2, "PPO ratio clipping")
    entropy_coeff: float = _param(0.01, "entropy bonus weight")
    critic_coeff: float = _param(0.5, "critic loss weight")
    max_grad_norm: float = _param(1.0, "gradient norm clipping")
    hidden: tuple[int, ...] = _param((64, 64), "hidden layer sizes of the actor and the critic MLPs (Tanh)")
    share_params: bool = _param(
        True, "one actor (and critic) MLP shared by all K obstacles; --no-share-params: one per obstacle index"
    )
    critic: str = _param(
        "central",
        "'central': each obstacle's value from its own and every obstacle's observation (MAPPO);"
        " 'local': from its own only (IPPO)",
    )
    checkpoint_every: int = _param(10, "write a checkpoint every this many batches (and at the end)")
    eval_episodes: int = _param(
        500, "episodes of the end-of-run evaluation: robot success against learned and random walkers (0: skip)"
    )
    threads: int = _param(1, "torch CPU threads")
    logger: str = _param(
        "csv",
        "TorchRL logger beside batches.csv: 'csv', 'tensorboard' or 'wandb' (offline), in <run>/logs; 'none': off",
    )
    rounds: int = _param(
        1,
        "with N > 1 alternate N times: the obstacles train against the current robot, then the robot"
        " (--robot-preset) trains against a mix of random and learned walkers",
    )
    robot_preset: str = _param("improved", "preset of the robot's training in a round (marl-nav train --preset)")
    robot_episodes: int = _param(3000, "training episodes of the robot in each round")
    robot_max_env_steps: int = _param(
        0, "env-step budget of the robot in each round (0: its preset's max_env_steps; the first bound reached ends it)"
    )
    robot_mix: str = _param(
        "random_walk",
        "the walkers the robot meets in a round besides the learned ones: each episode draws one of"
        " these and the round's learned policy, uniformly (a comma-separated list of obstacle policies)",
    )

    def __post_init__(self):
        from marl_nav.objectives import OBJECTIVES

        checks = {
            "objective": (self.objective in OBJECTIVES, ", ".join(sorted(OBJECTIVES))),
            "speed": (self.speed >= 0, ">= 0"),
            "max_steps": (self.max_steps >= 1, ">= 1"),
            "frames": (self.frames >= 1, ">= 1"),
            "num_envs": (self.num_envs >= 1, ">= 1"),
            "rollout_steps": (self.rollout_steps >= 1, ">= 1"),
            "epochs": (self.epochs >= 1, ">= 1"),
            "minibatch_size": (
                1 <= self.minibatch_size <= self.num_envs * self.rollout_steps,
                f"1..num_envs x rollout_steps ({self.num_envs * self.rollout_steps})",
            ),
            "lr": (self.lr > 0, "> 0"),
            "gamma": (0 <= self.gamma <= 1, "0..1"),
            "gae_lambda": (0 <= self.gae_lambda <= 1, "0..1"),
            "clip_epsilon": (self.clip_epsilon > 0, "> 0"),
            "entropy_coeff": (self.entropy_coeff >= 0, ">= 0"),
            "critic_coeff": (self.critic_coeff > 0, "> 0"),
            "max_grad_norm": (self.max_grad_norm > 0, "> 0"),
            "hidden": (len(self.hidden) >= 1 and min(self.hidden) >= 1, "one or more sizes >= 1"),
            "critic": (self.critic in CRITICS, ", ".join(CRITICS)),
            "checkpoint_every": (self.checkpoint_every >= 1, ">= 1"),
            "eval_episodes": (self.eval_episodes >= 0, ">= 0"),
            "threads": (self.threads >= 1, ">= 1"),
            "logger": (self.logger in LOGGERS, ", ".join(LOGGERS)),
            "rounds": (self.rounds >= 1, ">= 1"),
            "robot_episodes": (self.robot_episodes >= 1, ">= 1"),
            "robot_max_env_steps": (self.robot_max_env_steps >= 0, ">= 0 (0: the robot preset's budget)"),
        }
        self.refuse_invalid(checks)

    @property
    def batch_frames(self) -> int:
        """Env steps per collected batch."""
        return self.num_envs * self.rollout_steps

    @property
    def robot_args(self) -> dict:
        """Keyword arguments of the robot planner's factory."""
        return {"checkpoint": self.robot_checkpoint} if self.robot_checkpoint else {}
