"""PPO training of the robot, one flat loop over TorchRL parts (factories in `marl_nav.rl.factories`).

`marl-nav train --preset ppo` (docs/training.md). Per collected batch ([num_envs, rollout_steps],
TorchRL's `Collector` over the batched `NavEnv`, finished envs reset automatically):
1. the policy sequence acts: the robot's actor draws from the categorical of its logits (and writes
   the log-probability), the scenario's obstacle module moves the walkers, the env steps;
2. advantages: GAE over each env's T steps with the critic (`ClipPPOLoss.value_estimator`);
3. `epochs` passes of shuffled minibatches of `minibatch_size` env steps: `ClipPPOLoss` (clipped
   ratio objective, critic loss, entropy bonus), gradient-norm clipping, Adam step (`lr_schedule`
   'linear': the rate falls by lr / n after each of the budget's n batches);
4. every finished episode is logged; every `select_every` batches (and at the last) the greedy
   actor is validated on held-out training episodes and the best snapshot kept
   (`marl_nav.rl.selection`, as the DQN loops do).

With `init_actor` the actor starts from a saved actor file of the same layout (a fine-tune, e.g. of
the DAgger run's actor, docs/training.md) and the first `critic_warmup` batches train the critic
alone, so that the first advantages the actor sees come from a critic fitted to it.

The run stops after `max_env_steps` env steps (whole batches) or `episodes` episodes. The actor
and critic are `marl_nav.policies.ppo.PolicyNet`s (an MLP over the flat observation or a CNN over
the window); the `ppo` planner plays the saved actor greedily.

Outputs in the run directory: config.json, log.csv (one row per episode), batches.csv (one row per
batch: the loss terms, entropy, KL, clip fraction), model.pt (the final actor), best_model.pt and
selection.csv, fig3_rewards.png, fig4_success.png, summary.json, logs/ (the TorchRL logger).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import torch
from tensordict.nn import TensorDictSequential
from tqdm import tqdm

from marl_nav.files import atomic_write_bytes
from marl_nav.models import MODEL, atomic_torch_save
from marl_nav.policies.ppo import PPOPlanner, load_actor, ppo_payload
from marl_nav.rl import factories as F
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.runlog import EpisodeLog, RunningEpisodes, outcome_columns, write_summary
from marl_nav.rl.selection import Selection, end_evaluations

LOG_COLUMNS = ["episode", "return", "steps", "success", "collision", "timeout", "env_steps"]
LOGGED_TERMS = F.PPO_LOGGED_TERMS
BATCH_COLUMNS = ["batch", "env_steps", "episodes", "success", "reward", *LOGGED_TERMS]


def start_actor(net, path: str) -> None:
    """Load the weights of the actor file `path` into `net`; a one-line error naming the file and
    config field 'init_actor' when its observation layout, actions or network differ from the run's."""
    start = load_actor(path)
    mine = (net.layout, net.out, net.network, net.hidden, net.cnn_channels)
    theirs = (start.layout, start.out, start.network, start.hidden, start.cnn_channels)
    for what, a, b in zip(
        ("observation layout", "actions", "network", "hidden", "cnn_channels"), mine, theirs, strict=True
    ):
        if a != b:
            raise ValueError(f"config field 'init_actor' = {path!r}: its {what} is {b!r}, the run's {a!r}")
    net.load_state_dict(start.state_dict())


def train_ppo(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True) -> dict:
    """Train the robot with PPO per `cfg` into `out`; returns the summary also written to summary.json."""
    out = F.start_run(cfg, out, resume, "PPO")

    # --- the parts -------------------------------------------------------------------------
    scenario = F.make_scenario(cfg)
    env = F.make_env(cfg, seed=cfg.seed, scenario=scenario)
    actor, critic = F.make_robot_actor_critic(cfg, env)
    net = actor.module[0].module  # the actor's PolicyNet: saved as model.pt
    if cfg.init_actor:
        start_actor(net, cfg.init_actor)
    obstacles = F.make_obstacle_module(scenario, cfg.obstacle_policy)
    policy = TensorDictSequential(actor, *([obstacles] if obstacles is not None else []))
    loss_fn = F.make_ppo_loss(cfg, actor, critic, group=F.ROBOT)
    optimizer = torch.optim.Adam(loss_fn.parameters(), lr=cfg.lr)
    schedule = F.make_lr_schedule(cfg, optimizer)  # None: the constant rate
    collector = F.make_rollout_collector(env, policy, cfg, total_frames=cfg.max_env_steps)
    log = EpisodeLog(out / "log.csv", columns=LOG_COLUMNS)
    batches_log = EpisodeLog(out / "batches.csv", columns=BATCH_COLUMNS)
    logger = F.make_logger(cfg, out)
    selection = Selection(
        out, scenario, cfg.select_every, cfg.select_episodes, planner=PPOPlanner.from_network, payload=ppo_payload
    )
    atomic_write_bytes(out / "config.json", cfg.to_json().encode())
    counters = {"batch": 0, "env_steps": 0, "episode": 0, "updates": 0}

    n_envs = env.batch_size.numel()
    episodes = RunningEpisodes(n_envs)
    recent: list[int] = []
    timeline: list[list] = []  # [episode, env steps, wall seconds] after every batch of 100 episodes
    start, cpu_start = time.perf_counter(), time.process_time()
    bar = tqdm(total=cfg.max_env_steps, disable=not progress, unit="step", dynamic_ncols=True)
    for data in collector:
        # data: [n_envs, T]; the robot's entries [n_envs, T, 1, ...]
        counters["env_steps"] += data.numel()

        # --- PPO: GAE advantages, then epochs of shuffled minibatches (ClipPPOLoss, Adam) -------
        mean, steps = F.ppo_update(cfg, loss_fn, optimizer, data, critic_only=counters["batch"] < cfg.critic_warmup)
        counters["updates"] += steps
        lr = optimizer.param_groups[0]["lr"]  # this batch's rate
        if schedule is not None:
            schedule.step()
        collector.update_policy_weights_()
        counters["batch"] += 1

        # --- bookkeeping of finished episodes ------------------------------------------------
        rewards = data["next", "robot", "reward"].reshape(n_envs, -1).numpy()  # [n_envs, T]
        dones = data["next", "done"].reshape(n_envs, -1).numpy()
        outcomes = data["next", "robot", "info", "outcome"].reshape(n_envs, -1).numpy().astype(np.int64)
        ended = []
        for t, _, episode_return, steps, outcome in episodes.finished(rewards, dones, outcomes):
            log.add(
                episode=counters["episode"],
                **{"return": round(episode_return, 4)},
                steps=steps,
                **outcome_columns(outcome),
                env_steps=counters["env_steps"] - n_envs * (dones.shape[1] - 1 - t),
            )
            ended.append(log.rows[-1])
            counters["episode"] += 1
            if counters["episode"] % 100 == 0:
                timeline.append([counters["episode"], counters["env_steps"], round(time.perf_counter() - start, 2)])
        recent = (recent + [row["success"] for row in ended])[-100:]
        row = dict(
            batch=counters["batch"],
            env_steps=counters["env_steps"],
            episodes=len(ended),
            success=round(float(np.mean([r["success"] for r in ended])), 4) if ended else math.nan,
            reward=round(float(rewards.mean()), 5),
            **{key: round(value, 5) for key, value in mean.items()},
        )
        batches_log.add(**row)
        if logger is not None:
            for key in ("success", "reward", *LOGGED_TERMS):
                if not math.isnan(row[key]):
                    logger.log_scalar(f"train/{key}", float(row[key]), step=counters["env_steps"])
            logger.log_scalar("train/lr", lr, step=counters["env_steps"])
            if recent:
                logger.log_scalar("train/success_100", float(np.mean(recent)), step=counters["env_steps"])
        last = counters["env_steps"] >= cfg.max_env_steps or counters["episode"] >= cfg.episodes
        if cfg.select_every and (counters["batch"] % cfg.select_every == 0 or last):
            selection.evaluate(net, cfg, counters["episode"], counters["env_steps"])
            F.log_selection(logger, selection.rows[-1])
        bar.update(data.numel())
        bar.set_postfix(
            success100=f"{np.mean(recent):.2f}" if recent else "-",
            entropy=f"{mean['entropy']:.2f}",
            steps_s=f"{counters['env_steps'] / max(time.perf_counter() - start, 1e-9):.0f}",
            refresh=False,
        )
        if last:
            break
    bar.close()
    collector.shutdown()
    F.close_logger(logger)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    log.flush()
    batches_log.flush()
    atomic_torch_save(ppo_payload(net), out / MODEL)

    # --- the end: plots and a short greedy evaluation on the test maps ---------------------
    from marl_nav.rl import plots

    if cfg.figures:
        plots.training_figures(log.rows, out)
    net.eval()
    evaluation, best_evaluation = end_evaluations(net, cfg, out, selection, PPOPlanner.from_network, load_actor)
    counts = {
        "episodes": counters["episode"],
        "env_steps": counters["env_steps"],
        "batches": counters["batch"],
        "updates": counters["updates"],
    }
    return write_summary(
        out,
        counts,
        wall,
        cpu,
        log.rows,
        evaluation=evaluation,  # the final actor (model.pt)
        selection=selection.summary(),
        evaluation_best=best_evaluation,  # the selected actor (best_model.pt)
        timeline=timeline,
    )
