"""Imitation of a planner (DAgger), one flat loop: `marl-nav train --algorithm dagger` (docs/training.md).

The robot's actor learns to act as a reference planner (the `expert`, by default `hindsight` with
the actor's own sensing radius) on the training task, by dataset aggregation (DAgger: Ross, Gordon
and Bagnell 2011). Per round r of `rounds`:

1. `round_episodes` episodes of the training scenario (a share `mix_share` of them on the
   `mix_scenarios`, drawn per episode seed) are played on the core, one at a time, in
   `processes` worker processes: in round 0 the expert drives, in every later round the actor
   (greedy, under the shield with `drive_shield_depth`'s look-ahead, as the `ppo` planner plays it).
   In both, the expert is asked at every step what it would do there: the robot's observation and
   that action are the round's labels;
2. the labels join every earlier round's, and the actor takes `epochs` passes of shuffled
   minibatches of `minibatch_size` over all of them: cross-entropy of its logits against the
   expert's action, Adam (`lr`); with `labels = "scores"` against a distribution over every action
   instead (`soft_targets`: what the expert's sampled futures say each action costs); with
   `augment`, each label enters each pass mapped by one of the square grid's 8 rotations and
   reflections, drawn per label (`marl_nav.rl.symmetry`);
3. every finished episode is a row of log.csv (the round, who drove, outcome, steps) and each round
   a row of rounds.csv; every `select_every` rounds (and at the last) the actor is validated on
   held-out training episodes and the best snapshot kept as best_model.pt (`marl_nav.rl.selection`,
   played as it drives).

Why a plain PyTorch loop and not a TorchRL loss: the update is supervised (no returns, no value, no
target network), and the aggregated labels are a few hundred thousand rows held as one tensor;
TorchRL has no behaviour-cloning loss, and a replay buffer would only re-implement a shuffle.

The actor is the PPO preset's `marl_nav.policies.ppo.PolicyNet` (its file format, `ppo_payload`),
so the `ppo` planner plays the result (`--planner-arg ppo:checkpoint=RUN`). The expert must be a
`reset`/`act` planner that plays the training scenario (for `hindsight`: a robot-independent walker
behaviour and the swept or end collision reading); it senses what it documents, the actor only its
observation. The episodes of round r use the seeds `TRAIN_SEED_BASE + seed * SEED_STRIDE + r *
round_episodes + i`, disjoint from the test, validation and unseen-suite seeds
(`marl_nav.evaluation.seeds`). Rollouts draw no random numbers (the expert's own stream is seeded
per episode, the actor acts greedily), so a run's labels, curve and weights do not depend on
`processes` (tested).

Outputs in the run directory: config.json, log.csv, rounds.csv, model.pt (the final actor),
model-rR.pt after each round, best_model.pt and selection.csv, summary.json.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from marl_nav import core
from marl_nav.files import atomic_write_bytes
from marl_nav.models import MODEL, atomic_torch_save
from marl_nav.policies.ppo import PolicyNet, PPOPlanner, load_actor, observation_layout, ppo_payload
from marl_nav.rl import factories as F
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.runlog import EpisodeLog, outcome_columns, write_summary
from marl_nav.rl.selection import Selection, end_evaluations
from marl_nav.rl.symmetry import Symmetries, draw

TRAIN_SEED_BASE = 10_000_000  # above every frozen seed range (test, validation, unseen: below 3_001_000)
SEED_STRIDE = 10_000_000  # seeds of one training seed: rounds x round_episodes must stay below this
CHUNK = 25  # episodes per worker task
MIX_SALT = 0x4D4958  # the stream that picks an episode's scenario from its seed (`episode_scenarios`)
LOG_COLUMNS = ["episode", "round", "driver", "steps", "success", "collision", "timeout"]
ROUND_COLUMNS = ["round", "episodes", "labels", "new_labels", "success", "mean_steps", "loss", "accuracy", "wall"]


def make_expert(cfg: TrainConfig):
    """The planner the actor imitates: `cfg.expert` built with `cfg.expert_args` (registry)."""
    from marl_nav.policies.registry import make_planner

    try:
        return make_planner(cfg.expert, **cfg.expert_args)
    except ValueError as err:  # an unknown name or keyword: say which config fields hold them
        raise ValueError(
            f"config fields 'expert' / 'expert_args' ({cfg.expert!r}, {cfg.expert_args!r}): {err}"
        ) from None


def make_actor(cfg: TrainConfig, scenario) -> PolicyNet:
    """The actor: the PPO preset's PolicyNet over the scenario's local observation."""
    params = scenario.params()
    return PolicyNet(observation_layout(params), params.actions, cfg.hidden, cfg.network, cfg.cnn_channels)


def soft_targets(scores, cfg: TrainConfig) -> np.ndarray:
    """(A,) float32: the `labels = "scores"` target of one expert call, from its per-action tallies
    over M sampled futures (`policies.hindsight.Scores`). An action's cost is its mean over the
    futures of the steps to the goal, or `label_failure_steps` in a future it does not win; the
    target is softmax(-cost / `label_temperature`). The expert's own pick takes the most wins, then
    the fewest steps: with the default 200 steps per lost future, one more win out of 64 weighs as
    about 3 steps, so the two orders agree unless an action trades a rare loss for a shorter path."""
    cost = (scores.steps + (scores.futures - scores.wins) * cfg.label_failure_steps) / scores.futures
    logits = -(cost - cost.min()) / cfg.label_temperature
    weights = np.exp(logits)
    return (weights / weights.sum()).astype(np.float32)


def refuse_unscored(cfg: TrainConfig, expert) -> None:
    """`labels = "scores"` needs an expert that tallies every action each step (`last_scores`)."""
    if cfg.labels == "scores" and not hasattr(expert, "last_scores"):
        raise ValueError(
            f"config field 'labels' = 'scores' needs an expert that scores every action (hindsight);"
            f" expert {cfg.expert!r} does not"
        )


def driver(net: PolicyNet, cfg: TrainConfig) -> PPOPlanner:
    """The actor as it drives its rounds and is validated: greedy, under the shield with
    `drive_shield_depth`'s look-ahead (0: unshielded)."""
    depth = cfg.drive_shield_depth
    return PPOPlanner.from_network(net, shield=depth > 0, shield_depth=max(depth, 1))


def round_seeds(cfg: TrainConfig, r: int) -> np.ndarray:
    """The episode seeds of round r."""
    first = TRAIN_SEED_BASE + cfg.seed * SEED_STRIDE + r * cfg.round_episodes
    return first + np.arange(cfg.round_episodes, dtype=np.int64)


def episode_scenarios(cfg: TrainConfig, seeds: np.ndarray) -> np.ndarray:
    """(n,) int64: the scenario each episode seed plays, 0 for the training scenario, 1 + j for
    `mix_scenarios[j]`: with probability `mix_share` one of them, uniformly, from a salted stream
    of the seed (so a round's scenarios do not depend on the worker count)."""
    which = np.zeros(len(seeds), dtype=np.int64)
    if cfg.mix_share > 0:
        for i, seed in enumerate(seeds):
            rng = np.random.default_rng([int(seed), MIX_SALT])
            if rng.random() < cfg.mix_share:
                which[i] = 1 + rng.integers(len(cfg.mix_scenarios))
    return which


def mix_scenarios(cfg: TrainConfig) -> list:
    """The training scenario, then `mix_scenarios`, each with the run's overrides (`make_scenario`);
    a one-line error for one of another grid size (the position features and `augment`'s
    symmetries are the training grid's)."""
    scenarios = [F.make_scenario(cfg)] + [F.make_scenario(cfg, name) for name in cfg.mix_scenarios]
    first = scenarios[0].params()
    for name, scenario in zip(cfg.mix_scenarios, scenarios[1:], strict=True):
        params = scenario.params()
        if (params.width, params.height) != (first.width, first.height):
            raise ValueError(
                f"config field 'mix_scenarios': {name!r} is {params.width} x {params.height}, the training"
                f" scenario {cfg.scenario!r} {first.width} x {first.height}; allowed: maps of the training grid's size"
            )
    return scenarios


def play_labelled(cfg: TrainConfig, weights: dict | None, seeds: np.ndarray):
    """Play one episode per seed of the training scenario (or the one of `mix_scenarios` the seed
    draws, `episode_scenarios`); the expert drives when `weights` is None,
    else the actor with those weights. Returns the observations (N, D) float32 of every step, the
    expert's action at each (N,) int64 (with `labels = "scores"`: its `soft_targets`, (N, A)
    float32), and each episode's outcome and steps (n,) int64."""
    from marl_nav.policies import obstacle_policy
    from marl_nav.threads import single_threaded_torch

    scenarios, expert = mix_scenarios(cfg), make_expert(cfg)
    worlds = [(scenario, scenario.params(), obstacle_policy(scenario.obstacle_policy)) for scenario in scenarios]
    actor = None
    if weights is not None:
        net = make_actor(cfg, scenarios[0])
        net.load_state_dict(weights)
        actor = driver(net.eval(), cfg)
    observations, labels, outcomes, steps = [], [], [], []
    action = np.zeros(1, dtype=np.int64)
    with single_threaded_torch():
        for seed, which in zip(seeds, episode_scenarios(cfg, seeds), strict=True):
            scenario, params, drive = worlds[which]
            state = scenario.initial_state([int(seed)])
            expert.reset(scenario, state, int(seed))
            while True:
                robot_obs, obstacle_obs = core.observe(params, state)
                submoves = drive(obstacle_obs, state)
                label = int(expert.act(robot_obs[0], state))
                observations.append(robot_obs[0].astype(np.float32))
                labels.append(label if cfg.labels == "action" else soft_targets(expert.last_scores, cfg))
                action[0] = label if actor is None else actor.act_batch(robot_obs[:1])[0]
                result = core.step(params, state, action, submoves)
                if result.outcome[0] != core.Outcome.RUNNING:
                    break
            outcomes.append(int(result.outcome[0]))
            steps.append(int(state.t[0]))
    return (
        np.stack(observations),
        np.asarray(labels, dtype=np.int64) if cfg.labels == "action" else np.stack(labels),
        np.asarray(outcomes, dtype=np.int64),
        np.asarray(steps, dtype=np.int64),
    )


def _play_chunk(cfg_json: str, weights: dict | None, seeds: np.ndarray):
    """A worker task: `play_labelled` with the config sent as JSON."""
    import json

    torch.set_num_threads(1)
    return play_labelled(TrainConfig.from_dict(json.loads(cfg_json)), weights, seeds)


def play_round(cfg: TrainConfig, weights: dict | None, seeds: np.ndarray, pool=None, played=None):
    """`play_labelled` over `seeds` in chunks of CHUNK, in `pool` (None: this process); the chunks'
    results joined in seed order, so the round is the same whatever the number of workers.
    `played(n)` is called as each chunk's n episodes come back (a progress bar)."""
    chunks = [seeds[i : i + CHUNK] for i in range(0, len(seeds), CHUNK)]
    if pool is None:
        results = (play_labelled(cfg, weights, chunk) for chunk in chunks)
    else:
        payload = cfg.to_json()
        results = pool.map(_play_chunk, [payload] * len(chunks), [weights] * len(chunks), chunks)
    parts = []
    for part in results:  # in chunk order
        parts.append(part)
        if played is not None:
            played(len(part[2]))
    return tuple(np.concatenate([part[i] for part in parts]) for i in range(4))


def symmetries(cfg: TrainConfig, scenario) -> Symmetries | None:
    """With `cfg.augment`, the grid's symmetries on the actor's layout; a one-line error on a grid
    that is not square (its rotations are not maps of the grid)."""
    if not cfg.augment:
        return None
    params = scenario.params()
    if params.width != params.height:
        raise ValueError(
            f"config field 'augment' = True needs a square grid; scenario {cfg.scenario!r} is"
            f" {params.width} x {params.height}"
        )
    return Symmetries(observation_layout(params), params.width)


def fit(
    net: PolicyNet, optimizer, obs: torch.Tensor, labels: torch.Tensor, cfg: TrainConfig, generator, sym=None
) -> dict:
    """`epochs` passes of shuffled minibatches: cross-entropy against the expert's actions ((N,)
    int64) or soft targets ((N, A) float32), Adam; with `sym` (`--augment`) each label of a
    minibatch mapped by a symmetry drawn from `generator`. Returns the last pass's mean loss and
    accuracy (the actor's argmax against the action or the target's argmax)."""
    net.train()
    for _ in range(cfg.epochs):
        order = torch.randperm(len(labels), generator=generator)
        total_loss, correct = 0.0, 0
        for i in range(0, len(order), cfg.minibatch_size):
            index = order[i : i + cfg.minibatch_size]
            x, y = obs[index], labels[index]
            if sym is not None:
                x, y = sym.apply(x, y, draw(len(index), generator))
            logits = net.forward_flat(x)
            loss = torch.nn.functional.cross_entropy(logits, y)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            total_loss += loss.item() * len(index)
            correct += int((logits.argmax(-1) == (y if y.ndim == 1 else y.argmax(-1))).sum())
    net.eval()
    return {"loss": total_loss / len(labels), "accuracy": correct / len(labels)}


def train_dagger(cfg: TrainConfig, out: str | Path, resume: bool = False, progress: bool = True) -> dict:
    """Train the robot's actor by DAgger per `cfg` into `out`; returns the summary also in summary.json."""
    out = F.start_run(cfg, out, resume, "DAgger")

    # --- the parts -------------------------------------------------------------------------
    scenarios = mix_scenarios(cfg)  # the training scenario first
    scenario, expert = scenarios[0], make_expert(cfg)
    for each in scenarios:  # refuses a scenario early
        expert.reset(each, each.initial_state([int(round_seeds(cfg, 0)[0])]), 0)
    refuse_unscored(cfg, expert)
    net = make_actor(cfg, scenario).eval()
    sym = symmetries(cfg, scenario)
    optimizer = torch.optim.Adam(net.parameters(), lr=cfg.lr)
    generator = torch.Generator().manual_seed(cfg.seed)
    log = EpisodeLog(out / "log.csv", columns=LOG_COLUMNS)
    rounds_log = EpisodeLog(out / "rounds.csv", columns=ROUND_COLUMNS)
    logger = F.make_logger(cfg, out)
    selection = Selection(
        out, scenario, cfg.select_every, cfg.select_episodes, planner=lambda n: driver(n, cfg), payload=ppo_payload
    )
    atomic_write_bytes(out / "config.json", cfg.to_json().encode())
    pool = None
    if cfg.processes > 1:
        from marl_nav.evaluation.cells import make_pool

        pool = make_pool(cfg.processes)

    # every label so far, one tensor each (a round's new labels are appended, nothing is kept twice)
    observations = torch.zeros((0, net.obs_dim))
    labels = torch.zeros(0, dtype=torch.int64) if cfg.labels == "action" else torch.zeros((0, net.out))
    episode = 0
    start, cpu_start = time.perf_counter(), time.process_time()
    bar = tqdm(total=cfg.rounds * cfg.round_episodes, disable=not progress, unit="ep", dynamic_ncols=True)
    try:
        for r in range(cfg.rounds):
            # --- play: the expert drives round 0, the actor every later round; the expert labels
            weights = None if r == 0 else {k: v.detach().clone() for k, v in net.state_dict().items()}
            obs, acts, outcomes, steps = play_round(cfg, weights, round_seeds(cfg, r), pool, bar.update)
            for outcome, n in zip(outcomes, steps, strict=True):
                log.add(episode=episode, round=r, driver="expert" if r == 0 else "actor", steps=int(n),
                        **outcome_columns(int(outcome)))  # fmt: skip
                episode += 1
            observations = torch.cat([observations, torch.from_numpy(obs)])
            labels = torch.cat([labels, torch.from_numpy(acts)])

            # --- fit: every label so far, cross-entropy, Adam
            fitted = fit(net, optimizer, observations, labels, cfg, generator, sym)
            atomic_torch_save(ppo_payload(net), out / f"model-r{r}.pt")
            success = outcomes == core.Outcome.SUCCESS
            row = dict(
                round=r,
                episodes=len(outcomes),
                labels=len(labels),
                new_labels=len(acts),
                success=round(float(success.mean()), 4),
                mean_steps=round(float(steps[success].mean()), 3) if success.any() else "",
                loss=round(fitted["loss"], 5),
                accuracy=round(fitted["accuracy"], 5),
                wall=round(time.perf_counter() - start, 2),
            )
            rounds_log.add(**row)
            rounds_log.flush()
            log.flush()
            if logger is not None:
                for key in ("success", "loss", "accuracy", "labels"):
                    logger.log_scalar(f"train/{key}", float(row[key]), step=r)
            last = r == cfg.rounds - 1
            if cfg.select_every and ((r + 1) % cfg.select_every == 0 or last):
                selection.evaluate(net, cfg, episode, int(row["labels"]))  # every step played is labelled
                F.log_selection(logger, selection.rows[-1])
            bar.set_postfix(round=r, success=f"{row['success']:.2f}", labels=row["labels"])
    finally:
        bar.close()
        if pool is not None:
            pool.shutdown(cancel_futures=True)
    F.close_logger(logger)
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu_start
    atomic_torch_save(ppo_payload(net), out / MODEL)

    # --- the end: a short greedy evaluation on the test maps, played as the actor drives ----
    evaluation, best_evaluation = end_evaluations(net, cfg, out, selection, lambda n: driver(n, cfg), load_actor)
    counts = {"episodes": episode, "env_steps": len(labels), "rounds": cfg.rounds, "labels": len(labels)}
    results = {"evaluation": evaluation, "selection": selection.summary(), "evaluation_best": best_evaluation}
    return write_summary(out, counts, wall, cpu, log.rows, **results)
