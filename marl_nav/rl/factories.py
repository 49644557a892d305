"""TorchRL parts of a DQN run, one factory each, composed by `marl_nav.rl.train`.

The robot's keys are nested under its group, as `PettingZooWrapper` and `marl_nav.rl.NavEnv`
lay them out: ("robot", "observation") (B, 1, 8), ("robot", "action") (B, 1), and
("next", "robot", "reward" | "done" | "terminated"). The obstacles act in the same policy
sequence through a scripted `TensorDictModule` reading ("obstacle", "observation").
"""

from __future__ import annotations

import importlib
import logging
import math
import os
import warnings
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictSequential
from torchrl.collectors import Collector
from torchrl.data import (
    Categorical,
    Composite,
    LazyTensorStorage,
    TensorDictPrioritizedReplayBuffer,
    TensorDictReplayBuffer,
)
from torchrl.envs import MultiStepTransform
from torchrl.modules import EGreedyModule, QValueActor
from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

from marl_nav import core
from marl_nav.models import q_network
from marl_nav.policies import obstacle_policy
from marl_nav.rl.config import TrainConfig, scenario_overrides
from marl_nav.rl.modules import StackedMLP, direct_writes, is_import_reference, obstacle_module
from marl_nav.scenario import GENERATOR_OVERRIDES, Scenario, load_scenario

ROBOT, OBSTACLE = "robot", "obstacle"
OBS = (ROBOT, "observation")
ACTION = (ROBOT, "action")
ACTION_VALUE = (ROBOT, "action_value")
CHOSEN_VALUE = (ROBOT, "chosen_action_value")
REWARD, DONE, TERMINATED, TRUNCATED = (ROBOT, "reward"), (ROBOT, "done"), (ROBOT, "terminated"), (ROBOT, "truncated")
# What a stored transition keeps: the robot's side only (obstacle observations are not learned from).
TRANSITION_KEYS = [OBS, ACTION, ("next", OBS), ("next", REWARD), ("next", DONE), ("next", TERMINATED)]


def seed_everything(seed: int, threads: int) -> None:
    """Seed torch and numpy's global generator and set torch's thread count (every trainer's first step)."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    torch.set_num_threads(threads)


def start_run(cfg, out, resume: bool, what: str) -> Path:
    """The run directory of a loop that does not resume (PPO, DAgger), created, with every generator
    seeded (`seed_everything`); `resume` is refused in one line naming the run."""
    if resume:
        raise ValueError(f"{out}: a {what} run does not resume; train it again (a full run takes minutes)")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    seed_everything(cfg.seed, cfg.threads)
    return out


def robot_transitions(data):
    """The robot's part of collected data [*B, T], its agent dim (of size 1) dropped:
    ("robot", "observation") [*B, T, 8], ("robot", "action") [*B, T], ("next", "robot", "done") [*B, T, 1]...
    (the layout TorchRL's MultiStepTransform expects: time last, then the done's singleton)."""
    # Built with TensorDict._new_unsafe from views of the collected tensors (the replay buffer
    # copies them): `data.select(...)` and two nested squeezes cost several times more at B = 1.
    new, shape, device = TensorDict._new_unsafe, data.batch_size, data.device
    agent = len(shape)  # the robot group's agent dim, right after the batch and time dims
    robot, nxt = data.get(ROBOT), data.get("next").get(ROBOT)
    now = {"observation": robot.get("observation").squeeze(agent), "action": robot.get("action").squeeze(agent)}
    later = {key: nxt.get(key).squeeze(agent) for key in ("observation", "reward", "done", "terminated")}
    nested = new({ROBOT: new(later, batch_size=shape, device=device)}, batch_size=shape, device=device)
    return new({ROBOT: new(now, batch_size=shape, device=device), "next": nested}, batch_size=shape, device=device)


def make_scenario(cfg: TrainConfig, name: str | None = None) -> Scenario:
    """The training scenario (or `name`) with `scenario_overrides(cfg)`; the training scenario's
    walkers are the config's `obstacle_policy` when it names one (its validation episodes then meet
    them too). A fixed map `name` (no [generator]) leaves out the generator's task draws."""
    overrides = scenario_overrides(cfg)
    if name is None and cfg.obstacle_policy and not is_import_reference(cfg.obstacle_policy):
        overrides["obstacle_policy"] = cfg.obstacle_policy
    if name is not None and load_scenario(name).generator is None:
        # a test map's layout, start and goal are its own: the training's task draws (walker
        # count, start and goal) do not apply to it; its speed draw and world options do
        overrides = {k: v for k, v in overrides.items() if k not in GENERATOR_OVERRIDES}
    return load_scenario(name or cfg.scenario, **overrides)


def make_env(cfg: TrainConfig, seed: int, num_envs: int | None = None, scenario: Scenario | None = None):
    """The native batched TorchRL env of the training scenario, `num_envs` (default cfg) copies."""
    from marl_nav.rl.env import NavEnv

    return NavEnv(scenario or make_scenario(cfg), batch_size=[num_envs or cfg.num_envs], seed=seed)


def make_q_network(cfg: TrainConfig, obs_dim: int = 8, n_actions: int = 4) -> torch.nn.Module:
    """The Q-network: an MLP obs_dim - hidden... - n_actions with ReLU (paper 8-128-64-4), linear
    output; with `cfg.dueling`, value and advantage heads over the same trunk."""
    return q_network(obs_dim, n_actions, cfg.hidden, cfg.dueling)


def make_model(cfg: TrainConfig, env) -> QValueActor:
    """The robot's greedy Q-value actor over its group's nested keys."""
    # the composite spec (batch and agent dims included) lets the actor check the action's shape
    full = env.full_action_spec
    spec = Composite({ROBOT: Composite(action=full[ACTION], shape=full[ROBOT].shape)}, shape=full.shape)
    obs_dim = env.full_observation_spec[OBS].shape[-1]
    return q_value_actor(make_q_network(cfg, obs_dim, spec[ACTION].space.n), spec)


def q_value_actor(net, spec: Composite) -> QValueActor:
    """A greedy QValueActor of `net` on the robot's nested keys (`spec`: the robot's action spec)."""
    return QValueActor(
        net,
        in_keys=[OBS],
        spec=spec,
        action_space="categorical",
        action_key=ACTION,
        action_value_key=ACTION_VALUE,
        chosen_action_value_key=CHOSEN_VALUE,
    )


def make_exploration(cfg: TrainConfig, env) -> EGreedyModule:
    """Epsilon-greedy on the robot's action. With `eps_schedule="episode"` (the paper) its `eps`
    is set after each episode by `EpsilonSchedule`; with "linear" the loop calls its own `step`
    (linear annealing from eps_start to eps_min over `eps_frames` env steps)."""
    return EGreedyModule(
        env.full_action_spec[ACTION],
        eps_init=cfg.eps_start,
        eps_end=cfg.eps_min,
        annealing_num_steps=cfg.eps_frames,
        action_key=ACTION,
    )


def make_obstacle_module(scenario: Scenario, policy: str = ""):
    """The obstacles' behaviour as a module reading ("obstacle", "observation"): `policy` (a
    registered name, a saved ObstacleMLP path or an import reference, see
    `marl_nav.rl.modules.obstacle_module`), default the scenario's. None without obstacles, and
    None for a behaviour that needs the core state (a `mix:` of policies, a learned policy that
    observes its waypoint): NavEnv then drives the obstacles with the scenario's policy."""
    if scenario.n_obstacles == 0:
        return None
    spec = policy or scenario.obstacle_policy
    if not is_import_reference(spec) and obstacle_policy(spec).needs_state:
        return None
    return obstacle_module(spec, OBSTACLE)


def make_policy(actor: QValueActor, exploration: EGreedyModule, obstacles=None) -> TensorDictSequential:
    """One policy sequence for the whole env: robot Q-actor, its epsilon-greedy, the obstacles."""
    policy = TensorDictSequential(actor, exploration, *([obstacles] if obstacles is not None else []))
    return direct_writes(policy)  # same outputs, without tensordict's per-key write overhead


class EpsilonSchedule:
    """The paper's per-episode schedule (eq. 6): eps_0 = start, eps_{e+1} = max(min, eps_e * decay)."""

    def __init__(self, start: float, decay: float, minimum: float, value: float | None = None):
        self.decay, self.minimum = decay, minimum
        self.value = start if value is None else value

    def step(self) -> float:
        """Called after each finished episode; returns the epsilon of the next one."""
        self.value = max(self.minimum, self.value * self.decay)
        return self.value


def make_loss(cfg: TrainConfig, actor: QValueActor, reduction: str = "mean") -> DQNLoss:
    """DQNLoss on the robot's nested keys. `target='none'` is the paper's eq. 8 (delay_value=False:
    the Bellman target is computed from the same network, without gradient). `reduction="none"`
    (the lean loop's lanes) returns the loss of every sampled transition."""
    loss = DQNLoss(
        actor,
        loss_function=cfg.loss,
        delay_value=cfg.target != "none",
        double_dqn=cfg.double_dqn,
        action_space="categorical",
        reduction=reduction,
    )
    loss.set_keys(
        action=ACTION,
        action_value=ACTION_VALUE,
        value=CHOSEN_VALUE,
        reward=REWARD,
        done=DONE,
        terminated=TERMINATED,
        priority="td_error",
    )
    loss.make_value_estimator(gamma=cfg.gamma)
    return loss


def make_target_updater(cfg: TrainConfig, loss: DQNLoss):
    """HardUpdate every `target_update` gradient steps or SoftUpdate with `tau`; None without target net."""
    if cfg.target == "hard":
        return HardUpdate(loss, value_network_update_interval=cfg.target_update)
    if cfg.target == "soft":
        return SoftUpdate(loss, tau=cfg.tau)
    return None


def make_replay_buffer(cfg: TrainConfig) -> TensorDictReplayBuffer:
    """Uniform or prioritized replay over a LazyTensorStorage of `buffer_size` transitions.

    Storage and writer are `compilable`: their length and cursor are plain ints rather than
    multiprocessing values behind a lock (we never share the buffer between processes).
    """
    kwargs = dict(
        storage=LazyTensorStorage(cfg.buffer_size, compilable=True), batch_size=cfg.batch_size, compilable=True
    )
    if cfg.prioritized:
        return TensorDictPrioritizedReplayBuffer(
            alpha=cfg.priority_alpha, beta=cfg.priority_beta, priority_key="td_error", **kwargs
        )
    return TensorDictReplayBuffer(**kwargs)


def store(buffer: TensorDictReplayBuffer, transitions) -> None:
    """Write transitions [*B, T] into the replay buffer, in order.

    A single transition of a uniform buffer goes through `add`, which writes the same row at the
    same cursor as `extend` of a batch of one for about half the per-call cost (B = 1, the paper).
    """
    flat = transitions.reshape(-1)
    if flat.numel() == 1 and not isinstance(buffer, TensorDictPrioritizedReplayBuffer):
        buffer.add(flat[0])
    else:
        buffer.extend(flat)


def make_multistep(cfg: TrainConfig) -> MultiStepTransform | None:
    """n-step returns with TorchRL's MultiStepTransform (None for the paper's one-step target).

    Applied to each collected batch [n_envs, T] before it is stored, it rewrites a transition's
    reward into the discounted n-step sum, its next observation into the one n steps later (or
    the episode's end) and adds steps_to_next_obs, the exponent of gamma that DQNLoss's TD(0)
    target then uses. It keeps the last n steps of every env between batches.
    """
    if cfg.n_step == 1:
        return None
    return MultiStepTransform(
        n_steps=cfg.n_step, gamma=cfg.gamma, reward_keys=[REWARD], done_key=DONE, done_keys=[DONE, TERMINATED]
    )


def multistep_returns(multistep: MultiStepTransform, transitions):
    """Apply the n-step rewrite; None while it still holds the first n - 1 steps back.

    MultiStepTransform leaves the done flags of step t untouched, so a window cut short by a
    collision would bootstrap from the terminal observation. We carry a copy of `terminated`
    that the transform moves with the next observation, and use it as the window's terminal flag.
    """
    end = ("next", ROBOT, "terminated_at_end")
    transitions.set(end, transitions.get(("next", *TERMINATED)).clone())
    out = multistep.inv(transitions)
    if out is not None:
        out.set(("next", *TERMINATED), out.get(end))
        out.set(("next", *DONE), out.get(end) | out.get(("next", *DONE)))
        out = out.exclude(end, "gamma", "nonterminal", ("next", "original_reward"))
    return out


def make_optimizer(cfg: TrainConfig, loss: DQNLoss) -> torch.optim.Adam:
    return torch.optim.Adam(loss.parameters(), lr=cfg.lr)


# Two warnings torch logs while compiling on a CPU-only machine, both harmless here: inductor
# looks for a CUDA toolkit, and dynamo skips TorchRL's profiler annotations.
_COMPILE_NOISE = {
    "torch.utils.cpp_extension": "No CUDA runtime is found",
    "torch._dynamo.variables.ctx_manager": "Profiler record function",
}


class _DropMessage(logging.Filter):
    def __init__(self, prefix: str):
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith(self.prefix)


def _quiet_compile_logs() -> None:
    for name, prefix in _COMPILE_NOISE.items():
        logger = logging.getLogger(name)
        if not any(isinstance(f, _DropMessage) for f in logger.filters):
            logger.addFilter(_DropMessage(prefix))


def _unguarded_after_warmup(compiled_loss, warmup: int = 2):
    """`compiled_loss` that, after `warmup` calls, runs without dynamo's guard evaluation.

    DQNLoss reads a TensorDict and its own module tree, so its compiled forward carries about
    1800 guards (most on tensordict internals), re-checked on every call: about a quarter of
    the update's cost at batch 32 (benchmarks/train_throughput.py). Once the first calls have
    compiled the one graph a loop needs, `torch.compiler.set_stance(skip_guard_eval_unsafe=True)`
    runs that graph without re-checking them; the computation, and so every number, is the same.
    It is unsafe only if a later call would have needed another graph: a sample of another
    batch size or other keys than the warm-up's is refused here (the loops never make one), and
    a recompilation dynamo still detects is raised by torch, never run silently.
    """
    seen: list = []

    def call(sample):
        signature = (sample.batch_size, _layout(sample))
        if len(seen) < warmup:
            seen.append((signature, tuple(sample.keys(True, True))))
            return compiled_loss(sample)
        if signature != seen[-1][0]:
            raise ValueError(
                f"update: a sample of shape {tuple(sample.batch_size)} and keys {tuple(sample.keys(True, True))}"
                f" after warm-up samples of shape {tuple(seen[-1][0][0])} and keys {seen[-1][1]}; the compiled"
                " update takes one layout"
            )
        with torch.compiler.set_stance("default", skip_guard_eval_unsafe=True):
            return compiled_loss(sample)

    return call


def _layout(td) -> tuple:
    """A TensorDict's nested key structure, read off its key dicts (a few us; `keys(True, True)`
    costs tens of us per call)."""
    items = getattr(td, "_tensordict", None)
    if not isinstance(items, dict):  # another TensorDict type: its public key view
        return tuple(td.keys(True, True))
    return tuple((key, _layout(value) if isinstance(value, TensorDictBase) else None) for key, value in items.items())


def _lane_means(value: torch.Tensor) -> torch.Tensor:
    """Each lane's mean of a (batch, N) loss, over a contiguous row of its batch: the same
    summation order whatever the number of lanes (a mean over dim 0 of [batch, N] sums in
    another order)."""
    return value.transpose(0, 1).contiguous().mean(-1)


def _lane_mean_grad(value: torch.Tensor) -> torch.Tensor:
    """The gradient of `_lane_means(value).sum()` with respect to `value` (batch, N), taken by
    autograd itself, so it is bitwise the tangent that chain would pass on."""
    leaf = torch.zeros(value.shape, dtype=value.dtype, requires_grad=True)
    _lane_means(leaf).sum().backward()
    return leaf.grad


def make_update(
    cfg: TrainConfig, loss: DQNLoss, optimizer: torch.optim.Optimizer, per_lane: bool = False, skip_guards: bool = True
):
    """One gradient step on a sampled mini-batch: DQNLoss, backward, Adam step; returns the loss (0-dim).

    With `per_lane` (the lean loop: a [batch, N] sample and `reduction="none"`), the loss minimized
    is the sum over lanes of each lane's batch mean, so lane i's gradient is that of its own mean
    TD loss, and the step returns the N lane losses.

    With `cfg.compile`, the loss module's forward and the optimizer's step are `torch.compile`d
    apart (backward runs the graph AOTAutograd derived from the compiled forward). Compiling
    the whole step instead breaks the graph at `zero_grad` and `backward` and measured slower.
    The first call compiles (a few seconds); `loss` and `optimizer` stay the objects that are
    checkpointed (the compiled wrappers only call them). From the third call on, the compiled
    loss runs without dynamo's guard checks (`_unguarded_after_warmup`; `skip_guards=False`
    keeps them, for a value network whose compiled forward breaks into several graphs, such as
    TorchRL's vmapped `MultiAgentMLP`).
    """
    loss_call, optimizer_step = loss, optimizer.step
    if cfg.compile:
        # Dynamo's code cache outlives a run: each new run's modules recompile the same code
        # objects, and past torch._dynamo.config.recompile_limit it would silently fall back to
        # eager (other numerics) in the middle of a run. A fresh cache per run keeps every run
        # of a process (tests, benchmarks) identical to a run in its own process.
        torch._dynamo.reset()
        # tensordict 0.14.3 reads a deprecated dynamo flag while tracing; harmless, and noise in the CLI
        warnings.filterwarnings(
            "ignore", message=r"torch\._dynamo\.config\.inline_inbuilt_nn_modules", category=FutureWarning
        )
        _quiet_compile_logs()
        loss_call, optimizer_step = torch.compile(loss), torch.compile(optimizer.step)
        if skip_guards:
            loss_call = _unguarded_after_warmup(loss_call)

    params = [p for group in optimizer.param_groups for p in group["params"]]
    tangents: dict[torch.Size, torch.Tensor] = {}

    def update(sample):
        for p in params:  # optimizer.zero_grad(set_to_none=True), without its per-call profiler wrapper
            p.grad = None
        value = loss_call(sample)["loss"]
        if per_lane:
            with torch.no_grad():
                lanes = _lane_means(value)
            # d(sum of the lane means)/d(value) does not depend on value: backward from it directly
            tangent = tangents.get(value.shape)
            if tangent is None:
                tangent = tangents[value.shape] = _lane_mean_grad(value)
            value.backward(tangent)
            optimizer_step()
            return lanes
        value.backward()
        optimizer_step()
        return value.detach()

    return update


def make_collector(env, policy, cfg: TrainConfig) -> Collector:
    """Steps every env once per batch; the training loop stops it after `episodes` episodes.

    Set for a one-step batch: no trajectory ids (nothing reads them); no preallocated rollout
    buffer, so each batch is a fresh stack of the step and needs no defensive clone
    (`return_same_td`); the loop keeps nothing of a batch past its iteration but what the
    replay buffer copied.
    """
    return Collector(
        env,
        policy,
        frames_per_batch=env.batch_size.numel(),
        total_frames=-1,
        auto_register_policy_transforms=False,
        track_traj_ids=False,
        use_buffers=False,
        return_same_td=True,
    )


# ---------------------------------------------------------------------------------------------
# The obstacles' learning (MAPPO, `marl_nav.rl.train_obstacles`): group "obstacle" of ObstacleEnv

OBSTACLE_OBS, OBSTACLE_ACTION = (OBSTACLE, "observation"), (OBSTACLE, "action")
OBSTACLE_LOGITS, OBSTACLE_NOISE = (OBSTACLE, "logits"), (OBSTACLE, "noise")
OBSTACLE_LOG_PROB, OBSTACLE_VALUE = (OBSTACLE, "action_log_prob"), (OBSTACLE, "state_value")


def make_obstacle_scenario(cfg, name: str | None = None) -> Scenario:
    """The obstacles' scenario (or `name`) with the run's episode length and speed (if set)."""
    overrides = {"max_steps": cfg.max_steps} | ({"speed": cfg.speed} if cfg.speed else {})
    return load_scenario(name or cfg.scenario, **overrides)


def make_obstacle_env(cfg, seed: int, num_envs: int | None = None, scenario: Scenario | None = None, robot=None):
    """`num_envs` (default cfg) environments of `ObstacleEnv`: the frozen robot inside (`robot`,
    default the config's planner), the config's objective as the obstacles' rewards."""
    from marl_nav.rl.obstacle_env import ObstacleEnv

    return ObstacleEnv(
        scenario or make_obstacle_scenario(cfg),
        batch_size=[num_envs or cfg.num_envs],
        seed=seed,
        robot=robot if robot is not None else cfg.robot,
        objective_=cfg.objective,
        robot_args=cfg.robot_args if robot is None else None,
    )


def make_obstacle_actor(cfg, env):
    """The obstacles' stochastic actor: `ObstacleActorNet` (a `MultiAgentMLP`, shared parameters by
    default) writes the sub-move logits and noise, a `ProbabilisticActor` draws the sub-moves with
    `SubMoves` and writes their log-probability."""
    from tensordict.nn import TensorDictModule
    from torchrl.modules import ProbabilisticActor

    from marl_nav.objectives import objective
    from marl_nav.rl.modules import ObstacleActorNet, SubMoves

    extra = objective(cfg.objective).extra_obs_dim
    net = ObstacleActorNet(env.speed, env.n_obstacles, cfg.hidden, cfg.share_params, extra, cfg.objective)
    module = TensorDictModule(net, in_keys=[OBSTACLE_OBS], out_keys=[OBSTACLE_LOGITS, OBSTACLE_NOISE])
    return ProbabilisticActor(
        module,
        in_keys={"logits": OBSTACLE_LOGITS, "noise": OBSTACLE_NOISE},
        out_keys=[OBSTACLE_ACTION],
        spec=env.full_action_spec[OBSTACLE_ACTION],
        distribution_class=SubMoves,
        return_log_prob=True,
        log_prob_key=OBSTACLE_LOG_PROB,
    )


def make_obstacle_critic(cfg, env):
    """Each obstacle's value, ("obstacle", "state_value") [*B, K, 1], from `CentralCritic`."""
    from torchrl.modules import ValueOperator

    from marl_nav.rl.modules import CentralCritic

    obs_dim = env.full_observation_spec[OBSTACLE_OBS].shape[-1]
    central = "observations" if cfg.critic == "central" else "none"
    net = CentralCritic(obs_dim, env.n_obstacles, cfg.hidden, cfg.share_params, central)
    return ValueOperator(net, in_keys=[OBSTACLE_OBS], out_keys=[OBSTACLE_VALUE])


def make_ppo_loss(cfg, actor, critic, group: str = OBSTACLE):
    """TorchRL's `ClipPPOLoss` on a group's nested keys ("obstacle": K agents; "robot": one), with GAE
    advantages, each agent's standardized on their own."""
    from torchrl.objectives import ClipPPOLoss, ValueEstimators

    loss = ClipPPOLoss(
        actor_network=actor,
        critic_network=critic,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        critic_coeff=cfg.critic_coeff,
        normalize_advantage=True,
        normalize_advantage_exclude_dims=(-2,),  # the agent dim
    )
    loss.set_keys(
        reward=(group, "reward"),
        action=(group, "action"),
        sample_log_prob=(group, "action_log_prob"),
        value=(group, "state_value"),
        done=(group, "done"),
        terminated=(group, "terminated"),
        advantage=(group, "advantage"),
        value_target=(group, "value_target"),
    )
    loss.make_value_estimator(ValueEstimators.GAE, gamma=cfg.gamma, lmbda=cfg.gae_lambda)
    return loss


def make_lr_schedule(cfg, optimizer):
    """`cfg.lr_schedule`'s learning rate per collected batch: None ('constant'), or for 'linear' a
    `LambdaLR` that sets Adam's rate to lr x (1 - b / n) for batch b = 0..n-1 of the budget's
    n = ceil(max_env_steps / batch_frames) batches; step it after each batch's update."""
    if cfg.lr_schedule == "constant":
        return None
    n = max(1, math.ceil(cfg.max_env_steps / cfg.batch_frames))
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda b: max(0.0, 1.0 - b / n))


PPO_LOSS_TERMS = ("loss_objective", "loss_critic", "loss_entropy")  # what a PPO step minimizes, summed
PPO_LOGGED_TERMS = (*PPO_LOSS_TERMS, "entropy", "kl_approx", "clip_fraction")


def ppo_update(cfg, loss_fn, optimizer, data, critic_only: bool = False) -> tuple[dict[str, float], int]:
    """PPO on one collected batch [n_envs, T]: GAE advantages over each env's T steps (per agent,
    with the critic as it is before the batch), then `cfg.epochs` passes of shuffled minibatches of
    `cfg.minibatch_size` env steps: the summed ClipPPOLoss terms (`critic_only`: the critic's term
    alone, the actor gets no gradient), backward, gradient-norm clipping at `cfg.max_grad_norm`, an
    Adam step. Returns the batch means of `PPO_LOGGED_TERMS` and the number of gradient steps."""
    with torch.no_grad():
        loss_fn.value_estimator(
            data, params=loss_fn.critic_network_params, target_params=loss_fn.target_critic_network_params
        )
    flat = data.reshape(-1)
    stats = []
    for _ in range(cfg.epochs):
        for index in torch.randperm(len(flat)).split(cfg.minibatch_size):
            terms = loss_fn(flat[index])
            total = terms["loss_critic"] if critic_only else sum(terms[key] for key in PPO_LOSS_TERMS)
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            torch.nn.utils.clip_grad_norm_(loss_fn.parameters(), cfg.max_grad_norm)
            optimizer.step()
            stats.append(terms.select(*PPO_LOGGED_TERMS).detach())
    means = {key: float(torch.stack([s[key] for s in stats]).mean()) for key in PPO_LOGGED_TERMS}
    return means, len(stats)


# ---------------------------------------------------------------------------------------------
# The robot's PPO (`marl_nav.rl.train_ppo`): actor and critic over ("robot", "window" | "features")

WINDOW, FEATURES, LOGITS = (ROBOT, "window"), (ROBOT, "features"), (ROBOT, "logits")
LOG_PROB, STATE_VALUE = (ROBOT, "action_log_prob"), (ROBOT, "state_value")


def make_robot_actor_critic(cfg: TrainConfig, env):
    """The robot's stochastic actor (a `ProbabilisticActor` drawing ("robot", "action") from the
    categorical of `PolicyNet` logits, writing its log-probability) and its critic (a
    `ValueOperator` writing ("robot", "state_value")): two networks of the same shape, over the
    local window and features of NavEnv."""
    from tensordict.nn import TensorDictModule
    from torchrl.modules import ProbabilisticActor, ValueOperator

    from marl_nav.policies.ppo import PolicyNet, observation_layout

    layout = observation_layout(env.params)
    n_actions = env.full_action_spec[ACTION].space.n
    net = PolicyNet(
        layout, n_actions, cfg.hidden, cfg.network, cfg.cnn_channels, cfg.shield, cfg.blind_channels,
        cfg.shield_max_speed,
    )  # fmt: skip
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=[WINDOW, FEATURES], out_keys=[LOGITS]),
        in_keys={"logits": LOGITS},
        out_keys=[ACTION],
        spec=env.full_action_spec[ACTION],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
        log_prob_key=LOG_PROB,
    )
    value = PolicyNet(layout, 1, cfg.hidden, cfg.network, cfg.cnn_channels, blind=cfg.blind_channels)
    critic = ValueOperator(value, in_keys=[WINDOW, FEATURES], out_keys=[STATE_VALUE])
    return actor, critic


def make_rollout_collector(env, policy, cfg, total_frames: int | None = None) -> Collector:
    """Collects `cfg.batch_frames` env steps per batch ([num_envs, rollout_steps]), `total_frames`
    (default `cfg.frames`) in all, rounded up to whole batches. No trajectory ids: nothing reads
    them, and tracking them is a fifth of the collection's cost."""
    batches = -(-(total_frames or cfg.frames) // cfg.batch_frames)
    return Collector(
        env,
        policy,
        frames_per_batch=cfg.batch_frames,
        total_frames=batches * cfg.batch_frames,
        auto_register_policy_transforms=False,
        track_traj_ids=False,
    )


# the lean paper loop's parts (marl_nav.rl.paper_loop): N lanes, one per seed


def make_lane_envs(cfg: TrainConfig, seeds: list[int], scenarios: list[Scenario]):
    """The lanes' environments in one core State (lane i: the episode chain of NavEnv(seed=seeds[i]))."""
    from marl_nav.rl.env import LaneEnvs

    return LaneEnvs(scenarios, seeds, cfg.obstacle_policy or None)


def make_stacked_q_network(cfg: TrainConfig, seeds: list[int], scenario: Scenario) -> StackedMLP:
    """The lanes' Q-networks as one StackedMLP; lane i starts from the weights that
    `torch.manual_seed(seeds[i])` then `make_q_network` give (the global RNG is left as it was)."""
    params = scenario.params()
    obs_dim = core.robot_obs_dim(params)
    nets = []
    for seed in seeds:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(seed)
            nets.append(make_q_network(cfg, obs_dim, params.actions))
    return StackedMLP(nets)


def make_lane_actor(q_net: StackedMLP) -> QValueActor:
    """The greedy Q-value actor over the lanes: ("robot", "observation") [*, N, 8] -> actions [*, N]."""
    n, n_actions = q_net.n_lanes, q_net.sizes[-1]
    return q_value_actor(q_net, lane_action_spec(n, n_actions))


def lane_action_spec(n: int, n_actions: int = core.N_ROBOT_ACTIONS) -> Composite:
    """The robot's action spec over N lanes: ("robot", "action") categorical of shape (N,)."""
    return Composite({ROBOT: Composite(action=Categorical(n_actions, (n,), dtype=torch.int64), shape=(n,))})


def make_lane_storage(cfg: TrainConfig) -> LazyTensorStorage:
    """The lanes' replay memory: `buffer_size` rows, row t holding every lane's transition of step t."""
    return LazyTensorStorage(cfg.buffer_size, compilable=True)


def lane_transitions(obs, action, next_obs, result) -> TensorDict:
    """The lanes' transitions of one step as a TensorDict [N], in the layout `robot_transitions`
    gives a Collector batch: ("robot", "observation") (N, 8), ("robot", "action") (N,),
    ("next", "robot", "observation" | "reward" | "done" | "terminated") (N, 8) / (N, 1)."""
    new, cpu = TensorDict._new_unsafe, torch.device("cpu")
    shape = torch.Size([len(action)])
    done = result.terminated | result.truncated
    now = {"observation": torch.from_numpy(obs), "action": torch.from_numpy(np.asarray(action, dtype=np.int64))}
    later = {
        "observation": torch.from_numpy(next_obs),
        "reward": torch.from_numpy(result.reward).view(-1, 1),
        "done": torch.from_numpy(done).view(-1, 1),
        "terminated": torch.from_numpy(result.terminated).view(-1, 1),
    }
    nested = new({ROBOT: new(later, batch_size=shape, device=cpu)}, batch_size=shape, device=cpu)
    return new({ROBOT: new(now, batch_size=shape, device=cpu), "next": nested}, batch_size=shape, device=cpu)


class LaneReplay:
    """Writes and reads the lanes' `LazyTensorStorage` (`make_lane_storage`) on the lean loop's hot path.

    Row writes go through `storage.set` until the storage is full; from then on they go straight
    into its leaf tensors (the values `set` would write, without a TensorDict per step).
    `sample(index, lanes)` gathers every leaf at (index, lanes) into a TensorDict of the layout
    and values `storage.get((index, lanes))` gives. The storage stays the object that is
    checkpointed and restored.
    """

    def __init__(self, storage: LazyTensorStorage):
        self.storage = storage
        self._tree = None  # the storage's leaves as nested plain dicts, bound once it is full
        self._shapes, self._shape = None, None  # the last (index, lanes) shapes and their broadcast

    def write(self, cursor: int, obs, action, next_obs, result) -> None:
        storage = self.storage
        if self._tree is None:
            if len(storage) < storage.max_size:
                storage.set(cursor, lane_transitions(obs, action, next_obs, result))
                return
            self._tree = _leaf_tree(storage._storage)
            self._now, self._later = self._tree[ROBOT], self._tree["next"][ROBOT]
        now, later = self._now, self._later
        now["observation"][cursor] = torch.from_numpy(obs)
        now["action"][cursor] = torch.from_numpy(np.asarray(action, dtype=np.int64))
        later["observation"][cursor] = torch.from_numpy(next_obs)
        later["reward"][cursor, :, 0] = torch.from_numpy(result.reward)
        later["done"][cursor, :, 0] = torch.from_numpy(result.terminated | result.truncated)
        later["terminated"][cursor, :, 0] = torch.from_numpy(result.terminated)

    def sample(self, index: torch.Tensor, lanes: torch.Tensor) -> TensorDict:
        tree = self._tree if self._tree is not None else _leaf_tree(self.storage._storage)
        shapes = (index.shape, lanes.shape)
        if shapes != self._shapes:  # broadcast_shapes costs tens of us; the loop's shapes never change
            self._shapes, self._shape = shapes, torch.broadcast_shapes(*shapes)
        return _gather(tree, (index, lanes), self._shape)

    def __len__(self) -> int:
        return len(self.storage)


def _leaf_tree(td: TensorDict) -> dict:
    return {k: _leaf_tree(v) if isinstance(v, TensorDict) else v for k, v in td.items()}


def _gather(tree: dict, index, shape: torch.Size) -> TensorDict:
    cpu = torch.device("cpu")
    out = {k: _gather(v, index, shape) if isinstance(v, dict) else v[index] for k, v in tree.items()}
    return TensorDict._new_unsafe(out, batch_size=shape, device=cpu)


# ---------------------------------------------------------------------------------------------
# TorchRL loggers, for every trainer


LOGS = "logs"  # the TorchRL logger's folder inside a run directory


def make_logger(cfg, out, name: str | None = None):
    """The TorchRL logger of `cfg.logger` writing into `out`/logs (None for "none").

    csv: `CSVLogger` (logs/<name>/scalars/<scalar>.csv); tensorboard: `TensorboardLogger`
    (logs/<name>/events.*, so `tensorboard --logdir DIR` shows every run under DIR side by side);
    wandb: `WandbLogger` in offline mode (logs/wandb/offline-run-*; `wandb sync` uploads it later).
    `name` defaults to the run folder's name. Tensorboard and wandb are optional packages,
    imported here only: `pip install "marl-nav[loggers]"`. Any trainer with a `logger` config
    field calls this (`cfg` needs only `.logger`).
    """
    kind = cfg.logger
    if kind == "none":
        return None
    out = Path(out)
    name = name or out.name
    logdir = out / LOGS
    from torchrl.record.loggers import CSVLogger, TensorboardLogger, WandbLogger

    if kind == "csv":
        return CSVLogger(exp_name=name, log_dir=str(logdir))
    package = {"tensorboard": "tensorboard", "wandb": "wandb"}[kind]
    try:
        importlib.import_module(package)
    except ImportError:
        raise ImportError(
            f'--logger {kind} needs the {package} package: pip install "marl-nav[loggers]" (or pip install {package})'
        ) from None
    if kind == "tensorboard":
        return TensorboardLogger(exp_name=name, log_dir=str(logdir))
    os.environ.setdefault("WANDB_MODE", "offline")  # never the network: `wandb sync` uploads a run later
    os.environ.setdefault("WANDB_SILENT", "true")
    logdir.mkdir(parents=True, exist_ok=True)
    return WandbLogger(exp_name=name, offline=True, save_dir=str(logdir), project="marl-nav")


def log_episode(logger, row: dict, success_100: float) -> None:
    """One finished training episode's scalars, at step = the episode's number."""
    if logger is None:
        return
    step = int(row["episode"])
    for key, name in (("return", "return"), ("success", "success"), ("steps", "steps"), ("epsilon", "epsilon")):
        logger.log_scalar(f"train/{name}", float(row[key]), step=step)
    logger.log_scalar("train/success_100", float(success_100), step=step)
    if not math.isnan(row["mean_loss"]):
        logger.log_scalar("train/mean_loss", float(row["mean_loss"]), step=step)
    logger.log_scalar("train/env_steps", float(row["env_steps"]), step=step)


def log_selection(logger, row: dict) -> None:
    """One snapshot-selection validation (a row of selection.csv), at step = its episode."""
    if logger is not None:
        logger.log_scalar("validation/success", float(row["val_success"]), step=int(row["episode"]))


def log_scalars(logger, scalars: dict[str, float], step: int) -> None:
    """Scalars at one step; a NaN (e.g. a rate over no finished episode) is left out."""
    if logger is None:
        return
    for name, value in scalars.items():
        if not math.isnan(float(value)):
            logger.log_scalar(name, float(value), step=int(step))


def close_logger(logger) -> None:
    """Flush and close a logger's files (TensorBoard's writer, W&B's run)."""
    experiment = getattr(logger, "experiment", None)
    if experiment is None:
        return
    if hasattr(experiment, "close"):
        experiment.close()
    elif hasattr(experiment, "finish"):
        experiment.finish()
