"""Every hyper-parameter of a training run, in one documented dataclass.

`TrainConfig` is the single source of truth: the `marl-nav train` flags are generated from its
fields (the one-line help of each flag is the field's `help`), a preset is a set of field values,
and the config of a run is saved as JSON beside its checkpoints.

Presets:
- `paper`: the protocol exactly as the paper writes it (sec. 2.5-2.6): MLP 8-128-64-4 ReLU,
  Adam lr 1e-3, MSE, gamma 0.95, replay 2000, mini-batch 32, one gradient step per env step, the
  Bellman target from the same network (eq. 8, no target network), epsilon 0.99 * 0.995 per
  episode with floor 0.01 (eq. 6-7), 3000 episodes of at most 200 steps, one env.
- `improved` (ours, not the paper's): target network, Double DQN, Huber loss, n-step returns,
  prioritized replay and parallel envs; see docs/training.md for why each default was chosen.
- `robust` (ours): the same learner with a dueling head and more envs, over the local map with
  the goal field and the speed (`observation = "local"`), the wait action, on randomized tasks;
  bounded by env steps (`max_env_steps`) rather than episodes (docs/training.md).
- `ppo` (ours): TorchRL's ClipPPOLoss with GAE (`marl_nav.rl.train_ppo`), an actor-critic over
  the local window with the goal field, 5 actions (wait), many envs, a budget in env steps.
- `imitate` (ours): DAgger (`marl_nav.rl.train_imitate`): the PPO preset's actor learns to act as
  `hindsight` with the same 11x11 window, on the randomized tasks with mazes, 1x-6x.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import MISSING, asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from marl_nav.core.constants import ACTION_SETS, COLLISION_READINGS, LOCAL_CHANNELS, OBSERVATIONS
from marl_nav.scenario import OVERRIDES

LOSSES = ("l2", "smooth_l1")
EPS_SCHEDULES = ("episode", "linear")
LR_SCHEDULES = ("constant", "linear")
TARGETS = ("none", "hard", "soft")
LOOPS = ("lean", "collector")
LOGGERS = ("csv", "tensorboard", "wandb", "none")
ALGORITHMS = ("dqn", "ppo", "dagger")
CHANNELS = LOCAL_CHANNELS  # the local window's channels (--blind-channels)
NETWORKS = ("mlp", "cnn")
LABELS = ("action", "scores")  # DAgger: what is learned from the expert (marl_nav.rl.train_imitate)


def _param(default: Any, help: str) -> Any:
    return field(default=default, metadata={"help": help})


class JsonConfig:
    """A frozen config dataclass saved beside its run as JSON (`to_json`, `from_dict`, `load`)."""

    def refuse_invalid(self, checks: dict[str, tuple[bool, str]]) -> None:
        """One-line error for the first field whose check (ok, allowed values) fails."""
        for name, (ok, allowed) in checks.items():
            if not ok:
                raise ValueError(f"config field {name!r} = {getattr(self, name)!r} is invalid; allowed: {allowed}")

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2)

    @classmethod
    def from_dict(cls, data: dict, source: str = "<dict>"):
        """A config from a dict as written by `to_json` (unknown keys are an error naming `source`)."""
        known = {f.name: f for f in fields(cls)}
        unknown = sorted(set(data) - set(known))
        if unknown:
            raise ValueError(f"{source}: unknown config field(s) {', '.join(unknown)}; allowed: {', '.join(known)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**values)

    @classmethod
    def load(cls, path: str | Path):
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise FileNotFoundError(f"{path}: config file not found") from None
        except json.JSONDecodeError as err:
            raise ValueError(f"{path}: not valid JSON ({err.msg}, line {err.lineno})") from None
        return cls.from_dict(data, str(path))


@dataclass(frozen=True)
class TrainConfig(JsonConfig):
    """Hyper-parameters of one DQN training run (defaults: the paper protocol)."""

    preset: str = _param(
        "paper",
        "named set of defaults: 'paper' (as written in the paper), 'improved', 'robust', 'ppo' or 'imitate' (ours)",
    )
    algorithm: str = _param(
        "dqn",
        "'dqn' (the paper's, the DQN loops), 'ppo' (ClipPPOLoss with GAE, marl_nav.rl.train_ppo) or 'dagger'"
        " (imitation of --expert, marl_nav.rl.train_imitate)",
    )
    scenario: str = _param("train", "scenario to train on: a shipped name (train, A-D) or a TOML path")
    scenario_overrides: dict[str, Any] = field(
        default_factory=dict,
        metadata={
            "help": "scenario values replaced in training and in the end-of-run evaluation, as KEY=VALUE with a"
            " TOML value (e.g. speed=2 lidar_range=4 'rewards={goal=20}'); keys: "
            + ", ".join(sorted(OVERRIDES - {"max_steps", "diagonals", "actions", "collision", "obstacle_policy"}))
        },
    )
    obstacle_policy: str = _param(
        "",
        "obstacle behaviour while training: a registered name, an ObstacleMLP .pt or 'module:attr' ('': the scenario's)",
    )
    seed: int = _param(0, "seeds torch, numpy and the env: the same seed gives the same curve")
    diagonals: bool = _param(
        False,
        "beyond the paper: the robot also senses walkers on its 4 diagonal cells (observation 8 -> 12),"
        " in training and in the end-of-run evaluation",
    )
    actions: int = _param(
        4,
        "robot action set: 4 (paper), 5 (+ wait), 8 (+ diagonal moves), 9 (both); the Q-network scores that many",
    )
    collision: str = _param("swept", "dynamic-collision reading: swept (paper), end or enter (docs/env-spec.md)")
    observation: str = _param(
        "paper",
        "robot observation: paper (eq. 1), diagonals (the same as --diagonals) or local (an egocentric window;"
        " the Q-network reads it flat)",
    )
    sensing_radius: int = _param(0, "with --observation local: the window's R (0: the LiDAR range)")
    observe_speed: bool = _param(False, "with --observation local: append the obstacle speed k / 16")
    observe_goal_field: bool = _param(False, "with --observation local: a channel of static distances to the goal")
    observe_forecast: bool = _param(
        False, "with --observation local: append the walker forecast of the robot's next cells (env-spec section 10)"
    )
    lidar_noise: float = _param(0.0, "probability that a beam reading is replaced by a uniform valid one")
    map_noise: float = _param(0.0, "with --observation local: probability that a walker-layer cell flips")
    episodes: int = _param(3000, "training episodes (paper N = 3000)")
    max_steps: int = _param(200, "step limit of an episode (paper T = 200)")
    max_env_steps: int = _param(0, "stop after this many env steps even before --episodes (0: no limit)")
    hidden: tuple[int, ...] = _param((128, 64), "hidden layer sizes of the Q-network MLP (paper 128-64, ReLU)")
    dueling: bool = _param(False, "dueling Q-network: value and advantage heads over the MLP (paper: one output layer)")
    lr: float = _param(1e-3, "Adam learning rate (paper 0.001)")
    gamma: float = _param(0.95, "discount factor (paper 0.95)")
    buffer_size: int = _param(2000, "replay memory capacity in transitions (paper 2000)")
    batch_size: int = _param(32, "mini-batch size of one gradient step (paper 32)")
    learning_starts: int = _param(32, "transitions stored before the first gradient step (paper: one mini-batch)")
    updates_per_step: float = _param(1.0, "gradient steps per env step (paper 1)")
    eps_start: float = _param(0.99, "epsilon of the first episode (paper eq. 6: 0.99)")
    eps_decay: float = _param(0.995, "epsilon is multiplied by this after each episode (paper 0.995)")
    eps_min: float = _param(0.01, "epsilon floor (paper 0.01)")
    eps_schedule: str = _param(
        "episode",
        "'episode': eps *= eps_decay after each episode (paper eq. 6); 'linear': EGreedyModule's per-step annealing",
    )
    eps_frames: int = _param(20_000, "with --eps-schedule linear: env steps from eps_start to eps_min")
    loss: str = _param("l2", "TD loss: 'l2' (MSE, paper eq. 9) or 'smooth_l1' (Huber)")
    target: str = _param("none", "target network: 'none' (paper eq. 8: same network), 'hard' or 'soft' updates")
    target_update: int = _param(500, "with --target hard: copy the online weights every this many gradient steps")
    tau: float = _param(0.005, "with --target soft: Polyak factor, target <- (1 - tau) target + tau online")
    double_dqn: bool = _param(False, "Double DQN: the online net picks the next action, the target net rates it")
    n_step: int = _param(1, "n-step returns (1: the paper's one-step Bellman target)")
    prioritized: bool = _param(False, "prioritized replay (TorchRL PrioritizedReplayBuffer) instead of uniform")
    priority_alpha: float = _param(0.6, "with --prioritized: priority exponent alpha")
    priority_beta: float = _param(0.4, "with --prioritized: importance-sampling exponent beta")
    num_envs: int = _param(1, "parallel envs in the native batched env (paper 1)")
    network: str = _param(
        "mlp",
        "PPO: the actor's and critic's torso, 'mlp' over the flat observation or 'cnn' over the local window"
        " (then an MLP with the features)",
    )
    cnn_channels: tuple[int, ...] = _param((16, 32), "PPO with --network cnn: channels of the 3x3 conv layers")
    shield: bool = _param(
        False,
        "PPO: the actor plays under the one-step safety shield (marl_nav.policies.shield: moves a seen walker can"
        " spoil are vetoed when a safer one exists), in training and when played; needs --observation local",
    )
    shield_max_speed: int = _param(
        0,
        "PPO with --shield: the shield only in episodes whose walkers' speed k is at most this (0: every speed),"
        " the actor unshielded above it, as a planner with shield_max_speed plays; needs --observe-speed",
    )
    blind_channels: tuple[str, ...] = _param(
        (),
        "PPO: local-window channels the actor and critic never read (zeroed; e.g. walkers_before): an ablation of"
        " the sensing (the shield still sees them)",
    )
    rollout_steps: int = _param(128, "PPO: steps of every env per collected batch (a batch is num_envs x this)")
    epochs: int = _param(4, "PPO: passes over each batch; DAgger: over every label after each round")
    minibatch_size: int = _param(512, "PPO: env steps per gradient step; DAgger: labels per gradient step")
    gae_lambda: float = _param(0.95, "PPO: GAE lambda")
    clip_epsilon: float = _param(0.2, "PPO: ratio clipping")
    entropy_coeff: float = _param(0.01, "PPO: entropy bonus weight")
    init_actor: str = _param(
        "",
        "PPO: start the actor from this actor file (a PPO or DAgger run's model.pt or model-rR.pt) of the run's"
        " observation layout, actions and network; '': a fresh actor",
    )
    critic_warmup: int = _param(0, "PPO: the first this many batches train the critic only (the actor is kept)")
    critic_coeff: float = _param(0.5, "PPO: critic loss weight")
    max_grad_norm: float = _param(0.5, "PPO: gradient norm clipping")
    lr_schedule: str = _param(
        "constant",
        "PPO: 'constant', or 'linear': Adam's rate falls linearly over the budget, lr x (1 - b / n) in batch b of n",
    )
    expert: str = _param("hindsight", "DAgger: the planner the actor learns to act as (a registered name)")
    expert_args: dict[str, Any] = field(
        default_factory=dict,
        metadata={"help": "DAgger: the expert's keyword arguments as KEY=VALUE (e.g. radius=5 unseen=uniform)"},
    )
    rounds: int = _param(8, "DAgger: rounds of play and fit; the expert drives round 0, the actor every later one")
    round_episodes: int = _param(800, "DAgger: episodes per round, every step labelled with the expert's action")
    drive_shield_depth: int = _param(
        2, "DAgger: the actor drives its rounds (and is validated) under the shield with this look-ahead (0: none)"
    )
    processes: int = _param(2, "DAgger: worker processes playing the rounds (the run does not depend on it)")
    augment: bool = _param(
        False,
        "DAgger: every fit pass maps each label by one of the square grid's 8 rotations and reflections, drawn per"
        " label (marl_nav.rl.symmetry)",
    )
    mix_scenarios: tuple[str, ...] = _param(
        (),
        "DAgger: scenarios that a share mix_share of each round's episodes is played on (one drawn per episode"
        " seed), the others on --scenario; a fixed map keeps its own layout, start and goal",
    )
    mix_share: float = _param(0.0, "DAgger: the share of each round's episodes played on --mix-scenarios (0..1)")
    labels: str = _param(
        "action",
        "DAgger: what the actor learns from each expert call: 'action' (cross-entropy against its pick) or 'scores'"
        " (against softmax(-cost / label_temperature) of its per-action tallies; hindsight only)",
    )
    label_temperature: float = _param(1.0, "DAgger with --labels scores: the soft targets' temperature, in steps")
    label_failure_steps: int = _param(
        200, "DAgger with --labels scores: what a sampled future an action does not win costs, in steps"
    )
    checkpoint_every: int = _param(500, "write a checkpoint every this many episodes (and at the end)")
    eval_episodes: int = _param(100, "greedy evaluation episodes per test map at the end (0: skip)")
    eval_scenarios: tuple[str, ...] = _param(("A", "B", "C", "D"), "test maps of the final greedy evaluation")
    select_every: int = _param(
        100,
        "every this many episodes (PPO: collector batches; DAgger: rounds) and at the last, play the greedy network on held-out"
        " training episodes; the best snapshot is kept as best_model.pt (0: off; training itself is unchanged)",
    )
    select_episodes: int = _param(200, "validation episodes per selection evaluation (seeds 2,000,000 + i)")
    threads: int = _param(1, "torch CPU threads (1: reproducible and fastest for this small MLP)")
    loop: str = _param(
        "lean",
        "'lean': the paper loop stepping the core directly, one or many seeds in lockstep (--seeds);"
        " 'collector': TorchRL's Collector over NavEnv (every option: n-step, prioritized replay, several envs)",
    )
    logger: str = _param(
        "csv",
        "TorchRL logger beside log.csv: 'csv', 'tensorboard' or 'wandb' (offline), in <run>/logs; 'none': off",
    )
    figures: bool = _param(
        True,
        "write the run's Fig. 3 and Fig. 4 (PNG) at its end; --no-figures: skip them (seconds per run,"
        " e.g. in a sweep of short runs, whose summary plots every run's curve)",
    )
    compile: bool = _param(
        True,
        "torch.compile the gradient step (DQNLoss forward and Adam step): about half its CPU cost, after a"
        " few seconds of compiling at the first update (~20 s on a cold cache); rounds differently from"
        " --no-compile, so the two give different curves (docs/performance.md)",
    )

    def __post_init__(self):
        checks = {
            "preset": (self.preset in PRESETS, ", ".join(PRESETS)),
            "algorithm": (self.algorithm in ALGORITHMS, ", ".join(ALGORITHMS)),
            "network": (self.network in NETWORKS, ", ".join(NETWORKS)),
            "cnn_channels": (len(self.cnn_channels) >= 1 and min(self.cnn_channels) >= 1, "one or more sizes >= 1"),
            "rollout_steps": (self.rollout_steps >= 1, ">= 1"),
            "epochs": (self.epochs >= 1, ">= 1"),
            "minibatch_size": (self.minibatch_size >= 1, ">= 1"),
            "gae_lambda": (0 <= self.gae_lambda <= 1, "0..1"),
            "clip_epsilon": (self.clip_epsilon > 0, "> 0"),
            "entropy_coeff": (self.entropy_coeff >= 0, ">= 0"),
            "critic_coeff": (self.critic_coeff > 0, "> 0"),
            "max_grad_norm": (self.max_grad_norm > 0, "> 0"),
            "lr_schedule": (
                self.lr_schedule == "constant" or (self.lr_schedule in LR_SCHEDULES and self.algorithm == "ppo"),
                "constant, or linear with --algorithm ppo",
            ),
            "loss": (self.loss in LOSSES, ", ".join(LOSSES)),
            "target": (self.target in TARGETS, ", ".join(TARGETS)),
            "actions": (self.actions in ACTION_SETS, ", ".join(map(str, ACTION_SETS))),
            "collision": (self.collision in COLLISION_READINGS, ", ".join(COLLISION_READINGS)),
            "observation": (self.observation in OBSERVATIONS, ", ".join(OBSERVATIONS)),
            "diagonals": (not self.diagonals or self.observation != "local", "not with --observation local"),
            "sensing_radius": (self.sensing_radius >= 0, ">= 0"),
            "lidar_noise": (0 <= self.lidar_noise <= 1, "0..1"),
            "map_noise": (0 <= self.map_noise <= 1, "0..1"),
            "episodes": (self.episodes >= 1, ">= 1"),
            "max_steps": (self.max_steps >= 1, ">= 1"),
            "max_env_steps": (self.max_env_steps >= 0, ">= 0"),
            "hidden": (len(self.hidden) >= 1 and min(self.hidden) >= 1, "one or more sizes >= 1"),
            "lr": (self.lr > 0, "> 0"),
            "gamma": (0 <= self.gamma <= 1, "0..1"),
            "buffer_size": (self.buffer_size >= self.batch_size, f">= batch_size ({self.batch_size})"),
            "batch_size": (self.batch_size >= 1, ">= 1"),
            "learning_starts": (self.learning_starts >= 0, ">= 0"),
            "updates_per_step": (self.updates_per_step >= 0, ">= 0"),
            "eps_start": (0 <= self.eps_start <= 1, "0..1"),
            "eps_decay": (0 < self.eps_decay <= 1, "0 < decay <= 1"),
            "eps_min": (0 <= self.eps_min <= self.eps_start, f"0..eps_start ({self.eps_start})"),
            "eps_schedule": (self.eps_schedule in EPS_SCHEDULES, ", ".join(EPS_SCHEDULES)),
            "eps_frames": (self.eps_frames >= 1, ">= 1"),
            "target_update": (self.target_update >= 1, ">= 1"),
            "tau": (0 < self.tau <= 1, "0 < tau <= 1"),
            "double_dqn": (not self.double_dqn or self.target != "none", "needs --target hard or soft"),
            "n_step": (self.n_step >= 1, ">= 1"),
            "priority_alpha": (self.priority_alpha >= 0, ">= 0"),
            "priority_beta": (self.priority_beta >= 0, ">= 0"),
            "num_envs": (self.num_envs >= 1, ">= 1"),
            "checkpoint_every": (self.checkpoint_every >= 1, ">= 1"),
            "eval_episodes": (self.eval_episodes >= 0, ">= 0"),
            "select_every": (self.select_every >= 0, ">= 0"),
            "select_episodes": (self.select_episodes >= 1, ">= 1"),
            "threads": (self.threads >= 1, ">= 1"),
            "loop": (self.loop in LOOPS, ", ".join(LOOPS)),
            "logger": (self.logger in LOGGERS, ", ".join(LOGGERS)),
        }
        local_ppo = self.algorithm == "ppo" and self.observation == "local"
        checks["shield"] = (not self.shield or local_ppo, "false, or true with --algorithm ppo and --observation local")
        checks["shield_max_speed"] = (
            self.shield_max_speed == 0 or (self.shield_max_speed >= 1 and self.shield and self.observe_speed),
            "0, or an integer >= 1 with --shield and --observe-speed",
        )
        checks["blind_channels"] = (
            not self.blind_channels or (local_ppo and set(self.blind_channels) <= set(CHANNELS)),
            f"none, or with --algorithm ppo and --observation local some of {', '.join(CHANNELS)}",
        )
        checks["augment"] = (not self.augment or self.algorithm == "dagger", "false, or true with --algorithm dagger")
        checks["init_actor"] = (not self.init_actor or self.algorithm == "ppo", "'', or a file with --algorithm ppo")
        checks["critic_warmup"] = (
            self.critic_warmup == 0 or (self.critic_warmup >= 1 and self.algorithm == "ppo"),
            "0, or an integer >= 1 with --algorithm ppo",
        )
        checks["labels"] = (
            self.labels == "action" or (self.labels in LABELS and self.algorithm == "dagger"),
            "action, or scores with --algorithm dagger",
        )
        checks["mix_share"] = (
            0 <= self.mix_share <= 1
            and (self.mix_share == 0 or (bool(self.mix_scenarios) and self.algorithm == "dagger")),
            "0..1; above 0 only with --mix-scenarios and --algorithm dagger",
        )
        checks["mix_scenarios"] = (not self.mix_scenarios or self.mix_share > 0, "(), or scenarios with mix_share > 0")
        checks["label_temperature"] = (self.label_temperature > 0, "> 0")
        checks["label_failure_steps"] = (self.label_failure_steps >= 1, ">= 1")
        if self.algorithm == "ppo":  # PPO's own requirements: its loop, a budget, the local window for a CNN
            checks |= {
                "loop": (self.loop == "collector", "collector (PPO runs on TorchRL's Collector)"),
                "max_env_steps": (self.max_env_steps >= 1, ">= 1 (the PPO budget in env steps)"),
                "network": (self.network == "mlp" or self.observation == "local", "cnn needs --observation local"),
                "minibatch_size": (
                    self.minibatch_size <= self.batch_frames,
                    f"1..num_envs x rollout_steps ({self.batch_frames})",
                ),
            }
        checks |= {
            "rounds": (self.rounds >= 1, ">= 1"),
            "round_episodes": (self.round_episodes >= 1 and self.rounds * self.round_episodes < 10_000_000,
                               ">= 1, with rounds x round_episodes < 10,000,000"),
            "drive_shield_depth": (self.drive_shield_depth in (0, 1, 2), "0, 1, 2"),
            "processes": (self.processes >= 1, ">= 1"),
        }  # fmt: skip
        if self.algorithm == "dagger":  # the actor is the PPO preset's PolicyNet over the local window
            checks |= {
                "observation": (self.observation == "local", "local (DAgger's actor reads the local window)"),
                "shield": (not self.shield, "false with --algorithm dagger (the actor drives under --drive-shield-depth)"),
                "blind_channels": (not self.blind_channels, "none with --algorithm dagger"),
            }  # fmt: skip
        self.refuse_invalid(checks)
        own = {f.name for f in fields(self)}
        for key in self.scenario_overrides:
            if key in own:
                raise ValueError(
                    f"config field 'scenario_overrides': {key!r} is a config field of its own; set {key} instead"
                )
            if key not in OVERRIDES:
                allowed = ", ".join(sorted(OVERRIDES - own))
                raise ValueError(
                    f"config field 'scenario_overrides': {key!r} is not a scenario override; allowed: {allowed}"
                )
        if self.loop == "lean":
            # what the lean loop implements: the paper's algorithm, with any sizes and rates
            lean = {
                "num_envs": 1,
                "n_step": 1,
                "prioritized": False,
                "eps_schedule": "episode",
                "target": "none",
                "dueling": False,
            }
            beyond = [f"{k}={getattr(self, k)!r}" for k, v in lean.items() if getattr(self, k) != v]
            if beyond:
                raise ValueError(
                    f"config field 'loop' = 'lean' runs the paper's algorithm; {', '.join(beyond)} need"
                    " --loop collector"
                )

    @property
    def batch_frames(self) -> int:
        """PPO: env steps per collected batch."""
        return self.num_envs * self.rollout_steps

    @classmethod
    def from_dict(cls, data: dict, source: str = "<dict>") -> TrainConfig:
        """As `JsonConfig.from_dict`; a config written before the lean loop existed (no `loop`) is a Collector run."""
        return super().from_dict({"loop": "collector"} | dict(data), source)


# The `improved` preset: ours, chosen by the measurements in docs/training.md.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "improved": {
        "target": "hard",
        "target_update": 250,
        "double_dqn": True,
        "loss": "smooth_l1",
        "n_step": 3,
        "prioritized": True,
        "num_envs": 8,
        "buffer_size": 50_000,
        "batch_size": 64,
        "learning_starts": 1000,
        "updates_per_step": 0.25,
        "eps_schedule": "linear",
        "eps_frames": 20_000,
        "loop": "collector",
    },
    # `robust` (ours): the DQN family with every extra over the local map with the goal field, wait,
    # randomized tasks; docs/training.md gives its values and its measured results (no ablation yet:
    # what each part buys is not measured).
    "robust": {
        "observation": "local",
        "sensing_radius": 3,
        "observe_goal_field": True,
        "observe_speed": True,
        "actions": 5,
        "hidden": (256, 256),
        "dueling": True,
        "target": "hard",
        "target_update": 250,
        "double_dqn": True,
        "loss": "smooth_l1",
        "n_step": 3,
        "prioritized": True,
        "num_envs": 64,
        "buffer_size": 100_000,
        "batch_size": 128,
        "learning_starts": 3000,
        "updates_per_step": 0.0625,
        "lr": 5e-4,
        "gamma": 0.97,
        "eps_schedule": "linear",
        "eps_frames": 30_000,
        "episodes": 1_000_000,
        "max_env_steps": 80_000,
        "select_every": 1000,
        "checkpoint_every": 20_000,
        "compile": False,
        "loop": "collector",
        # randomized tasks: start and goal, 2-10 walkers, speed 1x-6x drawn per episode
        "scenario_overrides": {"speed": [1, 6], "n_obstacles": [2, 10], "random_start_goal": True},
    },
    # ours, beyond the paper: docs/training.md, "--preset ppo"
    "ppo": {
        "algorithm": "ppo",
        "loop": "collector",
        "observation": "local",
        "observe_goal_field": True,
        "observe_speed": True,
        "actions": 5,
        "num_envs": 128,
        "rollout_steps": 32,
        "epochs": 4,
        "minibatch_size": 1024,
        "hidden": (128, 128),
        "lr": 3e-4,
        "gamma": 0.99,
        "max_env_steps": 1_500_000,  # docs/training.md: the 200k budget of the first release was undertrained
        "episodes": 10_000_000,
        "select_every": 25,  # batches: 15 validations of 200 episodes over the run
        # the randomized task: start and goal, 2-8 walkers and their speed 1x-6x drawn per episode
        "scenario_overrides": {"speed": [1, 6], "n_obstacles": [2, 8], "random_start_goal": True},
    },
    # ours: docs/training.md, "--preset imitate": DAgger from `hindsight` with the same 11x11 window
    "imitate": {
        "algorithm": "dagger",
        "observation": "local",
        "sensing_radius": 5,
        "observe_goal_field": True,
        "observe_speed": True,
        "observe_forecast": True,
        "actions": 5,
        "hidden": (256, 256),
        "lr": 1e-3,
        "epochs": 8,
        "minibatch_size": 1024,
        "expert": "hindsight",
        "expert_args": {"radius": 5, "unseen": "uniform"},
        "select_every": 1,  # rounds
        "episodes": 10_000_000,
        "scenario_overrides": {
            "speed": [1, 6],
            "speed_weights": [2, 1, 1, 2, 2, 1],
            "n_obstacles": [2, 8],
            "random_start_goal": True,
            "maze_share": 0.25,
        },
    },
}


def scenario_overrides(cfg: TrainConfig) -> dict:
    """What a run changes in every scenario it plays (the training map and the test maps): the
    config's episode length and world options (action set, collision reading, observation and
    sensor noise), then its `scenario_overrides`."""
    overrides = {
        "max_steps": cfg.max_steps,
        "actions": cfg.actions,
        "collision": cfg.collision,
        "observation": "diagonals" if cfg.diagonals else cfg.observation,
        "sensing_radius": cfg.sensing_radius or None,
        "observe_speed": cfg.observe_speed,
        "observe_goal_field": cfg.observe_goal_field,
        "observe_forecast": cfg.observe_forecast,
        "lidar_noise": cfg.lidar_noise,
        "map_noise": cfg.map_noise,
    }
    return overrides | cfg.scenario_overrides


def preset(name: str, **overrides: Any) -> TrainConfig:
    """The config of a named preset, with some fields replaced."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; allowed: {', '.join(PRESETS)}")
    return replace(TrainConfig(preset=name, **PRESETS[name]), **overrides)


# ---------------------------------------------------------------------------------------------
# CLI flags generated from the dataclass


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_config_arguments(
    parser: argparse.ArgumentParser, cls=None, choices: dict | None = None, label: str = "paper"
) -> None:
    """One flag per field of `cls` (default `TrainConfig`), its help the field's, ending with
    "(`label`: default)"; `choices` maps fields to their allowed values. Every default is None,
    so that a preset (or a resumed run's config) fills the fields not given."""
    cls = TrainConfig if cls is None else cls
    if choices is None:
        choices = {
            "loss": LOSSES,
            "target": TARGETS,
            "eps_schedule": EPS_SCHEDULES,
            "lr_schedule": LR_SCHEDULES,
            "actions": sorted(ACTION_SETS),
            "collision": COLLISION_READINGS,
            "loop": LOOPS,
            "logger": LOGGERS,
            "observation": OBSERVATIONS,
            "algorithm": ALGORITHMS,
            "network": NETWORKS,
        }
    for f in fields(cls):
        default = f.default if f.default is not MISSING else f.default_factory()
        help_text = f"{f.metadata['help']} ({label}: {default!r})"
        if f.name == "preset":
            parser.add_argument(_flag(f.name), choices=list(PRESETS), default=None, help=f.metadata["help"])
        elif isinstance(default, bool):
            parser.add_argument(_flag(f.name), action=argparse.BooleanOptionalAction, default=None, help=help_text)
        elif isinstance(default, dict):
            parser.add_argument(_flag(f.name), nargs="+", default=None, metavar="KEY=VALUE", help=help_text)
        elif isinstance(default, tuple):  # an empty default (none) takes names, and none at all
            kind, nargs = (type(default[0]), "+") if default else (str, "*")
            parser.add_argument(
                _flag(f.name), type=kind, nargs=nargs, default=None, metavar=f.name.upper(), help=help_text
            )
        else:
            parser.add_argument(
                _flag(f.name), type=type(default), choices=choices.get(f.name), default=None, help=help_text
            )


def given_fields(args: argparse.Namespace, cls) -> dict[str, Any]:
    """The fields of config class `cls` the user gave a flag for (lists as tuples), preset aside."""
    return {
        f.name: tuple(v) if isinstance(v, list) else v
        for f in fields(cls)
        if f.name != "preset" and (v := getattr(args, f.name, None)) is not None
    }


def config_from_args(args: argparse.Namespace, base: TrainConfig | None = None) -> TrainConfig:
    """The preset (or `base`, e.g. a resumed run's config) with the flags the user gave applied."""
    given = given_fields(args, TrainConfig)
    for key in ("scenario_overrides", "expert_args"):
        if key in given:
            given[key] = parse_assignments(given[key], _flag(key))
    if base is not None:
        return replace(base, **given)
    return preset(args.preset or "paper", **given)


def parse_assignments(items, option: str) -> dict[str, Any]:
    """`["speed=2", "rewards={goal=20}"]` -> `{"speed": 2, "rewards": {"goal": 20}}`: each VALUE is
    read as a TOML value (a bare word that is not one stays a string)."""
    import tomllib

    values: dict[str, Any] = {}
    for item in items:
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"{option} {item!r}: must be KEY=VALUE, e.g. speed=2")
        try:
            values[key] = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            values[key] = text.strip()
    return values
