"""MAPPO training of the obstacles against a frozen robot, one flat loop over TorchRL parts.

The K obstacles of a scenario learn as one TorchRL group ("obstacle") of `ObstacleEnv`, where the
robot under test acts by itself; the parts come from `marl_nav.rl.factories`. Per collected batch
(`rollout_steps` steps of `num_envs` envs):

1. the obstacles' actor acts: a `MultiAgentMLP` (shared parameters by default) gives each obstacle
   the logits of its k sub-moves, drawn with the episode's noise (`SubMoves`); the frozen robot
   acts inside the env; the env steps under the core's rules and pays the objective's rewards;
2. GAE: the critic values every obstacle (its own observation and every obstacle's: MAPPO's
   centralized critic; `--critic local`: its own only), giving advantages and value targets;
3. `epochs` passes of shuffled minibatches through `ClipPPOLoss` (clipped surrogate
   + critic_coeff * value loss - entropy_coeff * entropy), gradient clipping, Adam;
4. every finished episode is logged (the robot's outcome, the obstacles' mean return), every
   batch's losses too (batches.csv, and the TorchRL logger of `cfg.logger` at step = env steps);
   checkpoints every `checkpoint_every` batches and at the end.

Outputs in the run directory: config.json, log.csv (one row per episode), batches.csv (one row
per batch), checkpoint.pt (full training state, for `--resume`), obstacles.pt (the learned
policy, an `ObstacleMLP`: what `--obstacle-policy` and a scenario's `obstacles.policy` load),
training.png, summary.json (with the robot's success against the learned and the scenario's
walkers on the test seeds) and the TorchRL logger's files under logs/.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from marl_nav import core
from marl_nav.files import atomic_write_bytes
from marl_nav.models import atomic_torch_save, save_obstacle_policy, torch_load
from marl_nav.rl import checkpoint as ckpt
from marl_nav.rl import factories as F
from marl_nav.rl.obstacle_config import ObstacleConfig
from marl_nav.rl.runlog import EpisodeLog, RunningEpisodes, outcome_columns

POLICY, CHECKPOINT = "obstacles.pt", "checkpoint.pt"
CHECKPOINT_FORMAT, CHECKPOINT_VERSION = "marl-nav/obstacle-checkpoint", 1
LOG_COLUMNS = ["episode", "return", "steps", "success", "collision", "dynamic_collision", "timeout", "env_steps"]
BATCH_COLUMNS = [
    "batch", "env_steps", "episodes", "success", "dynamic_collision", "reward",
    "loss_objective", "loss_critic", "loss_entropy", "entropy", "kl_approx", "clip_fraction",
]  # fmt: skip
LOGGED_TERMS = F.PPO_LOGGED_TERMS
# Fields a resumed run may change; any other difference makes the checkpoint a mismatch.
RESUMABLE_CHANGES = {"frames", "checkpoint_every", "eval_episodes", "threads", "logger"}


def train_obstacles(cfg: ObstacleConfig, out: str | Path, resume: bool = False, progress: bool = True) -> dict:
    """Train the obstacles per `cfg` into `out` (with `resume`, continue the run saved there).

    Returns the summary also written to summary.json.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    F.seed_everything(cfg.seed, cfg.threads)

    # --- the parts -------------------------------------------------------------------------
    env = F.make_obstacle_env(cfg, seed=cfg.seed)
    actor = F.make_obstacle_actor(cfg, env)
    net = actor.module[0].module  # the ObstacleActorNet: saved as obstacles.pt
    critic = F.make_obstacle_critic(cfg, env)
    loss_fn = F.make_ppo_loss(cfg, actor, critic)
    optimizer = torch.optim.Adam(loss_fn.parameters(), lr=cfg.lr)
    log = EpisodeLog(out / "log.csv", columns=LOG_COLUMNS)
    batches_log = EpisodeLog(out / "batches.csv", columns=BATCH_COLUMNS)
    logger = F.make_logger(cfg, out)
    counters = {"batch": 0, "env_steps": 0, "episode": 0, "env_episodes": [0] * env.n_envs}
    wall_before = 0.0

    if resume:
        state = load_checkpoint(out / CHECKPOINT, cfg)
        loss_fn.load_state_dict(state["loss_module"])
        optimizer.load_state_dict(state["optimizer"])
        counters.update(state["counters"])
        wall_before = state["wall_seconds"]
        ckpt.fast_forward_env(env, counters["env_episodes"])  # episodes in progress restart from their start
        log.rows = EpisodeLog.read(out / "log.csv")[: counters["episode"]]
        batches_log.rows = EpisodeLog.read(out / "batches.csv")[: counters["batch"]]
    else:
        atomic_write_bytes(out / "config.json", cfg.to_json().encode())
    remaining = cfg.frames - counters["env_steps"]
    collector = F.make_rollout_collector(env, actor, cfg, total_frames=max(remaining, cfg.batch_frames))
    if resume:
        ckpt.restore_rng(state)

    start = time.perf_counter()

    def elapsed() -> float:
        return wall_before + time.perf_counter() - start

    def save_checkpoint() -> None:
        log.flush()
        batches_log.flush()
        save_obstacle_policy(net.to_obstacle_mlp(), out / POLICY)
        np_state = np.random.get_state()
        atomic_torch_save(
            {
                "format": CHECKPOINT_FORMAT,
                "version": CHECKPOINT_VERSION,
                "config": cfg.to_json(),
                "counters": dict(counters),
                "wall_seconds": elapsed(),
                "loss_module": loss_fn.state_dict(),
                "optimizer": optimizer.state_dict(),
                "rng": {
                    "torch": torch.get_rng_state(),
                    "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]],
                },
            },
            out / CHECKPOINT,
        )

    # per-env accumulators of the running episode
    n_envs = env.n_envs
    episodes = RunningEpisodes(n_envs)
    recent: list[int] = [row["success"] for row in log.rows[-200:]]
    bar = tqdm(total=cfg.frames, initial=counters["env_steps"], disable=not progress, unit="step", dynamic_ncols=True)
    for data in collector if remaining > 0 else []:
        # data: [n_envs, rollout_steps]; the obstacle group's entries [n_envs, T, K, ...]
        counters["env_steps"] += data.numel()

        # --- PPO: GAE advantages per obstacle, then epochs of shuffled minibatches -------------
        mean, _ = F.ppo_update(cfg, loss_fn, optimizer, data)
        collector.update_policy_weights_()
        counters["batch"] += 1

        # --- bookkeeping of finished episodes ------------------------------------------------
        nxt = data["next", "obstacle"]
        rewards = nxt["reward"].mean((-2, -1)).numpy()  # [n_envs, T]: the obstacles' mean reward
        dones = data["next", "done"].squeeze(-1).numpy()
        outcomes = nxt["info", "outcome"][..., 0].numpy().astype(np.int64)
        ended = []
        for t, i, episode_return, steps, outcome in episodes.finished(rewards, dones, outcomes):
            log.add(
                episode=counters["episode"],
                **{"return": round(episode_return, 4)},
                steps=steps,
                **outcome_columns(outcome),
                dynamic_collision=int(outcome == core.Outcome.COLLISION_DYNAMIC),
                env_steps=counters["env_steps"] - n_envs * (dones.shape[1] - 1 - t),
            )
            ended.append(log.rows[-1])
            counters["episode"] += 1
            counters["env_episodes"][i] += 1
        recent = (recent + [row["success"] for row in ended])[-200:]
        batches_log.add(
            batch=counters["batch"],
            env_steps=counters["env_steps"],
            episodes=len(ended),
            success=round(float(np.mean([r["success"] for r in ended])), 4) if ended else math.nan,
            dynamic_collision=round(float(np.mean([r["dynamic_collision"] for r in ended])), 4) if ended else math.nan,
            reward=round(float(rewards.mean()), 5),
            **{key: round(value, 5) for key, value in mean.items()},
        )
        F.log_scalars(logger, _batch_scalars(batches_log.rows[-1]), step=counters["env_steps"])
        bar.update(data.numel())
        bar.set_postfix(
            robot_success=f"{np.mean(recent):.2f}" if recent else "-",
            reward=f"{rewards.mean():+.3f}",
            steps_s=f"{(counters['env_steps'] - (cfg.frames - remaining)) / max(time.perf_counter() - start, 1e-9):.0f}",
            refresh=False,
        )
        last = counters["env_steps"] >= cfg.frames
        if counters["batch"] % cfg.checkpoint_every == 0 or last:
            save_checkpoint()
        if last:
            break
    bar.close()
    collector.shutdown()
    F.close_logger(logger)
    wall = elapsed()

    # --- the end: the curve and the robot against the learned and the scenario's walkers -------
    from marl_nav.rl import plots

    log.flush()
    plots.obstacle_training_figure(log.rows, out / "training.png")
    evaluation = evaluate_against(cfg, out / POLICY) if cfg.eval_episodes else {}
    summary = {
        "episodes": counters["episode"],
        "env_steps": counters["env_steps"],
        "batches": counters["batch"],
        "wall_seconds": round(wall, 2),
        "robot_success_last_200": float(np.mean([r["success"] for r in log.rows[-200:]])) if log.rows else None,
        "evaluation": evaluation,
    }
    atomic_write_bytes(out / "summary.json", json.dumps(summary, indent=2).encode())
    return summary


def _batch_scalars(row: dict) -> dict[str, float]:
    """A row of batches.csv as the logger's scalars: the robot's outcomes, the reward, PPO's terms."""
    names = {"success": "train/robot_success", "dynamic_collision": "train/dynamic_collision"}
    names |= {"reward": "train/reward", "episodes": "train/episodes"}
    names |= {key: f"ppo/{key}" for key in LOGGED_TERMS}
    return {name: row[key] for key, name in names.items()}


def evaluate_walkers(cfg: ObstacleConfig, walkers: str, planner) -> dict:
    """`planner`'s outcome rates on `cfg.eval_episodes` test seeds of the obstacles' scenario
    (`F.make_obstacle_scenario`) with `walkers` (an obstacle policy spec) driving the obstacles."""
    from marl_nav.evaluation import eval_seeds, run_episodes

    robot = dict(getattr(planner, "scenario_overrides", None) or {})  # a learned robot's own settings
    scenario = F.make_obstacle_scenario(cfg).with_overrides(obstacle_policy=walkers, **robot)
    episodes = run_episodes(scenario, planner, eval_seeds(cfg.eval_episodes))
    return {
        "episodes": cfg.eval_episodes,
        "success": float(np.mean(episodes.outcome == core.Outcome.SUCCESS)),
        "dynamic_collision": float(np.mean(episodes.outcome == core.Outcome.COLLISION_DYNAMIC)),
        "timeout": float(np.mean(episodes.outcome == core.Outcome.TIMEOUT)),
    }


def evaluate_against(cfg: ObstacleConfig, policy: str | Path) -> dict:
    """The frozen robot on the test seeds, against the learned walkers and the scenario's own."""
    from marl_nav.policies.registry import make_planner

    planner = make_planner(cfg.robot, **cfg.robot_args)
    own = F.make_obstacle_scenario(cfg).obstacle_policy
    return {"learned": evaluate_walkers(cfg, str(policy), planner), own: evaluate_walkers(cfg, own, planner)}


def load_checkpoint(path: Path, cfg: ObstacleConfig) -> dict:
    """Read a checkpoint.pt and check it against the config of the run resuming it."""
    from marl_nav.models import CheckpointError

    state = torch_load(path, "checkpoint")
    if state.get("format") != CHECKPOINT_FORMAT or state.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"{path}: not an obstacle-training checkpoint (format {state.get('format')!r}, version"
            f" {state.get('version')!r}; allowed: {CHECKPOINT_FORMAT!r}, {CHECKPOINT_VERSION})"
        )
    ckpt.check_config(state, path, cfg, RESUMABLE_CHANGES)
    return state


# The planner that loads a round's robot run folder, by preset (any other preset: `dqn`, which
# loads every network a robot run writes, with the settings it records).
ROUND_PLANNERS = {"robust": "robust", "ppo": "ppo"}
ROUNDS_FILE = "rounds.json"


def alternate(cfg: ObstacleConfig, out: str | Path, progress: bool = True) -> list[dict]:
    """`cfg.rounds` alternating rounds; round r (folder `out/round-r`) has two runs:

    1. `obstacles/`: the obstacles train (`train_obstacles`) against the current robot: `cfg.robot`
       in round 1, the robot retrained in round r - 1 after that;
    2. `robot/`: the robot trains (`marl-nav train --preset cfg.robot_preset`, `cfg.robot_episodes`
       episodes or, if given, `cfg.robot_max_env_steps` env steps, whichever ends first, on
       `cfg.scenario`) against a mix of walkers: each episode draws, uniformly, one of
       `cfg.robot_mix` and the policies learned in rounds 1..r (`mix:` obstacle policies).

    Every round's checkpoints are kept. After each round the new robot is evaluated on the test
    seeds against every learned policy so far and against `cfg.robot_mix`'s first member; all of
    it goes to `out/rounds.json`. A round whose runs already finished (summary.json) is skipped,
    so a killed alternation continues where it stopped.
    """
    from dataclasses import replace

    from marl_nav.policies.registry import PLANNERS, make_planner
    from marl_nav.rl.config import preset
    from marl_nav.rl.train import train

    preset(cfg.robot_preset)  # an unknown preset: a one-line error before any work
    round_planner = ROUND_PLANNERS.get(cfg.robot_preset, "dqn")
    round_planner = round_planner if round_planner in PLANNERS else "dqn"
    out = Path(out)
    robot, robot_args = cfg.robot, cfg.robot_args
    learned: list[str] = []
    rounds: list[dict] = []
    mix_base = [m.strip() for m in cfg.robot_mix.split(",") if m.strip()]
    for r in range(1, cfg.rounds + 1):
        folder = out / f"round-{r}"
        round_cfg = replace(
            cfg, robot=robot, robot_checkpoint=robot_args.get("checkpoint", ""), rounds=1, seed=cfg.seed + r - 1
        )
        if (folder / "obstacles" / "summary.json").is_file():
            obstacles = json.loads((folder / "obstacles" / "summary.json").read_text())
        else:
            resume = (folder / "obstacles" / CHECKPOINT).is_file()
            obstacles = train_obstacles(round_cfg, folder / "obstacles", resume=resume, progress=progress)
        learned.append(str(folder / "obstacles" / POLICY))
        robot_cfg = preset(
            cfg.robot_preset,
            scenario=cfg.scenario,
            obstacle_policy="mix:" + ",".join([*mix_base, *learned]),
            episodes=cfg.robot_episodes,
            max_steps=cfg.max_steps,
            scenario_overrides={"speed": cfg.speed} if cfg.speed else {},
            seed=cfg.seed + r - 1,
            eval_scenarios=(cfg.scenario,),
            logger=cfg.logger,
        )
        if cfg.robot_max_env_steps:
            robot_cfg = replace(robot_cfg, max_env_steps=cfg.robot_max_env_steps)
        if not (folder / "robot" / "summary.json").is_file():
            resume = (folder / "robot" / ckpt.CHECKPOINT).is_file()
            train(robot_cfg, folder / "robot", resume=resume, progress=progress)
        robot, robot_args = round_planner, {"checkpoint": str(folder / "robot")}
        evaluation = {}
        if cfg.eval_episodes:
            planner = make_planner(robot, **robot_args)
            for label, walkers in [(mix_base[0], mix_base[0]), *((f"round-{i + 1}", p) for i, p in enumerate(learned))]:
                evaluation[label] = evaluate_walkers(cfg, walkers, planner)
        rounds.append(
            {
                "round": r,
                "obstacles": obstacles,
                "robot": str(folder / "robot"),
                "robot_against": evaluation,
            }
        )
        atomic_write_bytes(out / ROUNDS_FILE, json.dumps(rounds, indent=2).encode())
    return rounds
