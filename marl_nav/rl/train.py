"""DQN training of the robot, one flat loop over TorchRL parts (factories in `marl_nav.rl.factories`).

Per collector batch (one step of every env):
1. the policy sequence acts: Q-actor -> epsilon-greedy -> scripted obstacles, the env steps;
2. the robot's transitions go into the replay buffer;
3. gradient steps: sample a mini-batch, DQNLoss (TD target r + gamma * max_a' Q(s', a') * (1 -
   terminated)), Adam step (compiled with `cfg.compile`), target-network update if any, new
   priorities if prioritized;
4. every finished episode is logged; epsilon decays once per episode (paper eq. 6); every
   `select_every` episodes the greedy network is validated on held-out training episodes
   (`marl_nav.rl.selection`); checkpoints every `checkpoint_every` episodes.

Outputs in the run directory: config.json, log.csv, checkpoint.pt (full training state),
model.pt (the final Q-network weights), best_model.pt and selection.csv (the selected snapshot
and its validations), fig3_rewards.png, fig4_success.png, summary.json.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from marl_nav.files import atomic_write_bytes
from marl_nav.models import BEST_MODEL, load_model
from marl_nav.rl import checkpoint as ckpt
from marl_nav.rl import factories as F
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.runlog import EpisodeLog, RunningEpisodes, outcome_columns, write_summary
from marl_nav.rl.selection import Selection, evaluate_greedy


def train(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True) -> dict:
    """Train per `cfg`, writing into `out`; with `resume`, continue the run saved in `out`.

    Returns a summary: episodes, env steps, wall-clock seconds, last-100 success rate, evaluation.
    """
    out = Path(out)
    if cfg.algorithm == "ppo":  # ClipPPOLoss with GAE, its own flat loop (marl_nav.rl.train_ppo)
        from marl_nav.rl.train_ppo import train_ppo

        return train_ppo(cfg, out, resume=resume, progress=progress)
    if cfg.algorithm == "dagger":  # imitation of a planner, its own flat loop (marl_nav.rl.train_imitate)
        from marl_nav.rl.train_imitate import train_dagger

        return train_dagger(cfg, out, resume=resume, progress=progress)
    if cfg.loop == "lean":  # the paper protocol's lean loop, one lane (marl_nav.rl.paper_loop)
        from marl_nav.rl import paper_loop

        return paper_loop.run([cfg], [out], resume=resume, progress=progress)[0]
    out.mkdir(parents=True, exist_ok=True)
    F.seed_everything(cfg.seed, cfg.threads)

    # --- the parts -------------------------------------------------------------------------
    scenario = F.make_scenario(cfg)
    env = F.make_env(cfg, seed=cfg.seed, scenario=scenario)
    actor = F.make_model(cfg, env)
    q_net = actor[0].module  # the bare MLP, saved alone in model.pt
    exploration = F.make_exploration(cfg, env)
    policy = F.make_policy(actor, exploration, F.make_obstacle_module(scenario, cfg.obstacle_policy))
    loss_fn = F.make_loss(cfg, actor)
    target_updater = F.make_target_updater(cfg, loss_fn)
    optimizer = F.make_optimizer(cfg, loss_fn)
    update = F.make_update(cfg, loss_fn, optimizer)  # compiled with cfg.compile
    compiling = cfg.compile
    buffer = F.make_replay_buffer(cfg)
    multistep = F.make_multistep(cfg)
    schedule = F.EpsilonSchedule(cfg.eps_start, cfg.eps_decay, cfg.eps_min)
    log = EpisodeLog(out / "log.csv")
    logger = F.make_logger(cfg, out)
    counters = {"episode": 0, "env_steps": 0, "updates": 0, "update_credit": 0.0, "env_episodes": [0] * cfg.num_envs}
    wall_before = 0.0  # seconds spent before a resume

    if resume:
        state = ckpt.load_checkpoint(out / ckpt.CHECKPOINT, cfg)
        ckpt.restore_training(state, loss_fn, optimizer, buffer, env)
        schedule.value = state["epsilon"]
        counters.update(state["counters"])
        wall_before = state["wall_seconds"]
        log.rows = EpisodeLog.read(out / "log.csv")[: counters["episode"]]
    else:
        atomic_write_bytes(out / "config.json", cfg.to_json().encode())
    selection = Selection(
        out, scenario, cfg.select_every, cfg.select_episodes, state.get("selection") if resume else None
    )
    exploration.eps.fill_(schedule.value)
    collector = F.make_collector(env, policy, cfg)
    if resume:
        ckpt.restore_rng(state)  # after the collector's set-up, which may draw random numbers

    def save_checkpoint() -> None:
        log.flush()
        ckpt.save_checkpoint(
            out,
            cfg,
            q_net,
            loss_fn,
            optimizer,
            buffer,
            env,
            schedule.value,
            counters,
            wall_before + elapsed(),
            selection.state_dict(),
        )

    # per-env accumulators of the running episode
    n_envs = env.batch_size.numel()
    episodes = RunningEpisodes(n_envs)
    loss_sum, loss_count = 0.0, 0
    ep_loss_start = np.zeros((n_envs, 2))  # (loss_sum, loss_count) when the episode began
    recent = [row["success"] for row in log.rows[-100:]]
    timeline: list[list] = []  # [episode, env steps, wall seconds] every 100 episodes

    start, cpu_start = time.perf_counter(), time.process_time()

    def elapsed() -> float:
        return time.perf_counter() - start

    bar = tqdm(total=cfg.episodes, initial=counters["episode"], disable=not progress, unit="ep", dynamic_ncols=True)
    batches = collector if counters["episode"] < cfg.episodes else []  # a resumed run may be complete
    for data in batches:
        # data: [n_envs, 1], one step of every env
        counters["env_steps"] += n_envs
        if cfg.eps_schedule == "linear":
            exploration.step(n_envs)
            schedule.value = float(exploration.eps)
        transitions = F.robot_transitions(data)
        if multistep is not None:
            transitions = F.multistep_returns(multistep, transitions)  # [n_envs, T], rewritten
        if transitions is not None and transitions.numel():  # multistep holds the first n - 1 back
            F.store(buffer, transitions)

        # --- learning: `updates_per_step` gradient steps per env step once the buffer is warm ---
        if len(buffer) >= max(cfg.learning_starts, cfg.batch_size):
            counters["update_credit"] += n_envs * cfg.updates_per_step
            while counters["update_credit"] >= 1.0:
                counters["update_credit"] -= 1.0
                sample = buffer.sample()
                if compiling:  # the first call of this process compiles: seconds of a silent bar
                    bar.set_postfix_str("compiling the gradient step (first one only)", refresh=True)
                    compiling = False
                loss = update(sample)
                if target_updater is not None:
                    target_updater.step()
                if cfg.prioritized:
                    buffer.update_tensordict_priority(sample)
                loss_sum += loss.item()
                loss_count += 1
                counters["updates"] += 1

        # --- bookkeeping of finished episodes ---------------------------------------------
        nxt = data["next", "robot"]
        finished = episodes.finished(nxt["reward"].numpy(), nxt["done"].numpy(), nxt["info", "outcome"].numpy())
        episode_before = counters["episode"]
        for _, i, episode_return, steps, outcome in finished:
            counted = loss_count - ep_loss_start[i, 1]
            row = dict(
                episode=counters["episode"],
                **{"return": round(episode_return, 4)},
                steps=steps,
                **outcome_columns(outcome),
                epsilon=schedule.value,
                mean_loss=(loss_sum - ep_loss_start[i, 0]) / counted if counted else math.nan,
                env_steps=counters["env_steps"],
            )
            log.add(**row)
            recent = (recent + [row["success"]])[-100:]
            F.log_episode(logger, row, float(np.mean(recent)))
            counters["episode"] += 1
            counters["env_episodes"][i] += 1
            if cfg.eps_schedule == "episode":
                exploration.eps.fill_(schedule.step())  # eq. 6: the next episode's epsilon
            ep_loss_start[i] = (loss_sum, loss_count)
            bar.update(1)
            if counters["episode"] % 100 == 0:  # wall clock is kept out of log.csv, which must reproduce
                timeline.append([counters["episode"], counters["env_steps"], round(wall_before + elapsed(), 2)])
            if selection.due(counters["episode"], last=counters["episode"] >= cfg.episodes):
                selection.evaluate(q_net, cfg, counters["episode"], counters["env_steps"])
                F.log_selection(logger, selection.rows[-1])
            if counters["episode"] % cfg.checkpoint_every == 0 or counters["episode"] >= cfg.episodes:
                save_checkpoint()
            if counters["episode"] >= cfg.episodes:
                break
        if counters["episode"] > episode_before:
            bar.set_postfix(
                success100=f"{np.mean(recent):.2f}",
                eps=f"{schedule.value:.3f}",
                steps_s=f"{counters['env_steps'] / max(elapsed(), 1e-9):.0f}",
                refresh=False,
            )
        if counters["episode"] >= cfg.episodes:
            break
        if cfg.max_env_steps and counters["env_steps"] >= cfg.max_env_steps:
            if selection.due(counters["episode"], last=True):
                selection.evaluate(q_net, cfg, counters["episode"], counters["env_steps"])
            save_checkpoint()
            break
    bar.close()
    collector.shutdown()
    F.close_logger(logger)
    wall = wall_before + elapsed()
    cpu = time.process_time() - cpu_start

    # --- the end: plots and a short greedy evaluation on the test maps ---------------------
    from marl_nav.rl import plots

    log.flush()
    if cfg.figures:
        plots.training_figures(log.rows, out)
    evaluation = evaluate_greedy(q_net, cfg) if cfg.eval_episodes else {}
    best_evaluation = {}
    if cfg.eval_episodes and selection.best_payload is not None:
        best_evaluation = evaluate_greedy(load_model(out / BEST_MODEL), cfg)
    counts = {"episodes": counters["episode"], "env_steps": counters["env_steps"], "updates": counters["updates"]}
    return write_summary(
        out,
        counts,
        wall,  # the training loop, all sessions of a resumed run
        cpu,  # CPU time of the training loop in this process
        log.rows,
        evaluation=evaluation,  # the final weights (model.pt)
        selection=selection.summary(),
        evaluation_best=best_evaluation,  # the selected weights (best_model.pt)
        timeline=timeline,
    )
