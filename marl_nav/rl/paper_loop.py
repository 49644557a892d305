"""The paper protocol's lean DQN loop: one seed, or many seeds in lockstep, stepping the core directly.

`--loop lean` (the paper preset's default). N seeds run as N independent lanes in one process
(`marl-nav train --preset paper --seeds 0-9 --out DIR`; one seed is N = 1):
- env: `LaneEnvs`, one core `State` of N environments; lane i plays the episode chain of
  `NavEnv(seed=seeds[i])`, its obstacles driven by the scenario's numpy policy;
- Q-networks: `StackedMLP`, the N lanes' 8-128-64-4 MLPs as stacked parameters; lane i's initial
  weights are those `torch.manual_seed(seeds[i])` gives a single run's MLP;
- acting (eq. 7): per lane, rand() < epsilon_i -> a random move, else argmax_a Q_i(s, a);
- replay: a TorchRL `LazyTensorStorage` of `buffer_size` rows of N transitions, written directly
  (row t holds every lane's step t); lane i samples its own `batch_size` row indices, so it only
  ever reads its own transitions;
- update: TorchRL's `DQNLoss` (compiled with `cfg.compile`) on the [batch, N] sample with
  `reduction="none"`, summed over lanes of each lane's batch mean: lane i's gradient is exactly
  the gradient of its own mean-squared TD error (eq. 9; target r + gamma * max_a' Q_i(s', a') *
  (1 - terminated), the same network, eq. 8); one Adam over the stacked parameters;
- epsilon_i decays after each of lane i's episodes (eq. 6); every lane logs, selects its best
  snapshot and checkpoints in its own run folder, exactly as a single run does.

Every random number of lane i comes from its own `torch.Generator` seeded with seeds[i]
(exploration, then the mini-batch indices), and the env's from its own episode-seed chain, so a
lane never depends on the others. Adam over stacked parameters is elementwise, with one step
count per tensor: it equals N separate Adams because every lane takes a gradient step at the
same iterations (they start learning together and step together). A lane that has finished
keeps stepping (its results are written and never touched again) until the last lane ends.

Outputs per lane folder: those of `marl_nav.rl.train` (config.json, log.csv, checkpoint.pt,
model.pt, best_model.pt, selection.csv, the figures, summary.json) and the TorchRL logger's files
under logs/.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from marl_nav import core
from marl_nav.files import atomic_write_bytes
from marl_nav.models import BEST_MODEL, CHECKPOINT, load_model
from marl_nav.rl import checkpoint as ckpt
from marl_nav.rl import factories as F
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.runlog import EpisodeLog, write_summary
from marl_nav.rl.selection import Selection, evaluate_greedy

COLLISIONS = np.array([int(o) for o in core.COLLISIONS])


@dataclass
class Lane:
    """One seed's run: its folder, log, selection, epsilon, counters and running episode."""

    cfg: TrainConfig
    out: Path
    log: EpisodeLog
    selection: Selection
    logger: object
    generator: torch.Generator
    epsilon: float
    counters: dict = field(default_factory=lambda: {"episode": 0, "env_steps": 0, "updates": 0, "update_credit": 0.0})
    ep_return: float = 0.0
    ep_steps: int = 0
    loss_sum: float = 0.0
    loss_count: int = 0
    ep_loss_start: tuple[float, int] = (0.0, 0)
    wall_before: float = 0.0
    timeline: list = field(default_factory=list)
    active: bool = True
    summary: dict | None = None

    def finished(self) -> bool:
        return _done(self.cfg, self.counters)


def _done(cfg: TrainConfig, counters: dict) -> bool:
    return counters["episode"] >= cfg.episodes or bool(cfg.max_env_steps and counters["env_steps"] >= cfg.max_env_steps)


def run(
    cfgs: list[TrainConfig],
    outs: list[Path],
    resume: bool | Sequence[bool] = False,
    progress: bool = True,
    scenarios=None,
    workers: int = 1,
    position: int | None = None,
):
    """Train the lanes `cfgs[i]` (equal but for the seed) into `outs[i]`, in lockstep; returns their summaries.

    `workers` > 1 splits the lanes into that many contiguous groups, each trained in lockstep in its
    own spawned process (one core each): a lane's files do not depend on the lanes beside it, so the
    split changes wall clock only (`summary.json`'s seconds are its process's). `position` places
    the progress bar (tqdm's `position`: one line per worker).

    With `resume`, every lane continues from its own checkpoint.pt (a list: lane i resumes if
    `resume[i]`, else starts afresh); lanes already finished are skipped, and lanes checkpointed
    at different env steps (a kill between two lanes' writes, or fresh lanes beside resumed ones)
    run as separate lockstep groups, one after the other. `scenarios` (tests) gives each lane its
    own training scenario; the default is every lane's `cfg.scenario`.
    """
    outs = [Path(o) for o in outs]
    base = cfgs[0]
    if any(replace(c, seed=base.seed) != base for c in cfgs):
        raise ValueError("lockstep lanes must share every config field but the seed")
    if workers < 1:
        raise ValueError(f"workers: {workers} is not allowed; it must be at least 1")
    resumes = [resume] * len(cfgs) if isinstance(resume, bool) else list(resume)
    if workers > 1 and len(cfgs) > 1:
        return _run_split(cfgs, outs, resumes, progress, scenarios, min(workers, len(cfgs)))
    if scenarios is None:
        scenarios = [F.make_scenario(base)] * len(cfgs)
    states = [
        ckpt.load_checkpoint(o / CHECKPOINT, c) if r else None for c, o, r in zip(cfgs, outs, resumes, strict=True)
    ]
    summaries: list[dict | None] = [None] * len(cfgs)
    groups: dict[int, list[int]] = {}
    for i, state in enumerate(states):
        if state is not None and _done(cfgs[i], state["counters"]) and (outs[i] / "summary.json").is_file():
            summaries[i] = json.loads((outs[i] / "summary.json").read_text())  # finished before the kill
            continue
        groups.setdefault(state["counters"]["env_steps"] if state else 0, []).append(i)
    for _, members in sorted(groups.items()):
        results = _lockstep(
            [cfgs[i] for i in members],
            [outs[i] for i in members],
            [states[i] for i in members],
            [scenarios[i] for i in members],
            progress,
            position,
        )
        for i, summary in zip(members, results, strict=True):
            summaries[i] = summary
    return summaries


def _run_split(cfgs, outs, resumes: list[bool], progress: bool, scenarios, workers: int) -> list[dict]:
    """`run` over `workers` spawned processes, lanes in contiguous groups; every group runs to its
    end (its checkpoints are kept) before the first group's error, if any, is raised."""
    from concurrent.futures import as_completed

    from marl_nav.evaluation import make_pool

    cut = np.linspace(0, len(cfgs), workers + 1).round().astype(int)
    groups = [list(range(a, b)) for a, b in zip(cut[:-1], cut[1:], strict=True)]
    summaries: list[dict | None] = [None] * len(cfgs)
    errors = []
    with make_pool(workers) as pool:
        futures = {
            pool.submit(
                run,
                [cfgs[i] for i in g],
                [outs[i] for i in g],
                [resumes[i] for i in g],
                progress,
                None if scenarios is None else [scenarios[i] for i in g],
                1,
                position,
            ): g
            for position, g in enumerate(groups)
        }
        for future in as_completed(futures):
            try:
                results = future.result()
            except Exception as err:  # noqa: BLE001 - the other groups finish first
                errors.append(err)
                continue
            for i, summary in zip(futures[future], results, strict=True):
                summaries[i] = summary
    if errors:
        raise errors[0]
    return summaries


def _seeds_label(seeds: list[int]) -> str:
    if len(seeds) == 1:
        return f"seed {seeds[0]}"
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        return f"seeds {seeds[0]}-{seeds[-1]}"
    return f"{len(seeds)} seeds"


def _lockstep(cfgs, outs, states, scenarios, progress: bool, position: int | None = None) -> list[dict]:
    n = len(cfgs)
    cfg = cfgs[0]
    torch.set_num_threads(cfg.threads)
    resumed = states[0] is not None

    # --- the parts -------------------------------------------------------------------------
    q_net = F.make_stacked_q_network(cfg, [c.seed for c in cfgs], scenarios[0])
    actor = F.make_lane_actor(q_net)
    loss_fn = F.make_loss(cfg, actor, reduction="none")
    optimizer = F.make_optimizer(cfg, loss_fn)
    storage = F.make_lane_storage(cfg)
    lanes: list[Lane] = []
    for i, (c, out) in enumerate(zip(cfgs, outs, strict=True)):
        out.mkdir(parents=True, exist_ok=True)
        state = states[i]
        lane = Lane(
            cfg=c,
            out=out,
            log=EpisodeLog(out / "log.csv"),
            selection=Selection(out, scenarios[i], c.select_every, c.select_episodes, state and state["selection"]),
            logger=F.make_logger(c, out),
            generator=torch.Generator().manual_seed(c.seed),
            epsilon=c.eps_start,
        )
        if state is None:
            atomic_write_bytes(out / "config.json", c.to_json().encode())
        lanes.append(lane)
    if resumed:
        envs = ckpt.restore_lanes(states, lanes, q_net, optimizer, storage, scenarios, cfg.obstacle_policy)
    else:
        envs = F.make_lane_envs(cfg, [c.seed for c in cfgs], scenarios)
    update = F.make_update(cfg, loss_fn, optimizer, per_lane=True)  # compiled with cfg.compile
    replay = F.LaneReplay(storage)
    compiling = cfg.compile
    lane_index = torch.arange(n)
    n_actions = envs.params.actions  # the scenario's action set (4: the paper's)
    eps = np.array([lane.epsilon for lane in lanes])
    cursor = int(states[0]["replay"]["cursor"]) if resumed else 0

    start, cpu_start = time.perf_counter(), time.process_time()

    def elapsed() -> float:
        return time.perf_counter() - start

    def save(lane: Lane, i: int) -> None:
        lane.log.flush()
        ckpt.save_lane_checkpoint(lane, i, q_net, optimizer, storage, cursor, envs, lane.wall_before + elapsed())

    total = sum(c.episodes for c in cfgs)
    bar = tqdm(
        total=total,
        initial=sum(lane.counters["episode"] for lane in lanes),
        disable=not progress,
        unit="ep",
        dynamic_ncols=True,
        desc=_seeds_label([c.seed for c in cfgs]),
        position=position,
    )
    for i, lane in enumerate(lanes):
        lane.active = not lane.finished()
        if not lane.active:  # killed after its last checkpoint, before its summary
            lane.summary = _finish(lane, q_net.lane(i), lane.wall_before, 0.0)
    while any(lane.active for lane in lanes):
        # --- act (eq. 7): per lane, a random move with probability epsilon, else the greedy one ---
        draws = torch.stack([torch.rand(2, generator=lane.generator) for lane in lanes]).numpy()
        explore = draws[:, 0] < eps
        action = np.minimum((draws[:, 1] * n_actions).astype(np.int64), n_actions - 1)
        if not explore.all():
            with torch.inference_mode():
                greedy = q_net(torch.from_numpy(envs.robot_obs)[None])[0].argmax(-1).numpy()
            action = np.where(explore, action, greedy)

        # --- step every lane's env and store its transition in row `cursor` -------------------
        obs = envs.robot_obs
        result = envs.step(action)
        replay.write(cursor, obs, action, envs.robot_obs, result)
        cursor = (cursor + 1) % cfg.buffer_size

        # --- learning: each lane samples its own mini-batch, one stacked DQNLoss + Adam step ---
        for lane in lanes:
            lane.counters["env_steps"] += 1
        learning = len(replay) >= max(cfg.learning_starts, cfg.batch_size)
        if learning:
            for lane in lanes:
                lane.counters["update_credit"] += cfg.updates_per_step
        while learning and lanes[0].counters["update_credit"] >= 1.0:
            index = torch.stack(
                [torch.randint(len(replay), (cfg.batch_size,), generator=lane.generator) for lane in lanes], 1
            )
            if compiling:  # the first call of this process compiles: seconds of a silent bar
                bar.set_postfix_str("compiling the gradient step (first one only)", refresh=True)
                compiling = False
            lane_loss = update(replay.sample(index, lane_index)).numpy()  # (N,) each lane's mean TD loss
            for i, lane in enumerate(lanes):
                lane.counters["update_credit"] -= 1.0
                lane.counters["updates"] += 1
                lane.loss_sum += float(lane_loss[i])
                lane.loss_count += 1

        # --- bookkeeping: every lane's finished episode, as a single run logs it --------------
        reward = result.reward
        ended = np.flatnonzero(result.terminated | result.truncated)
        for i, lane in enumerate(lanes):
            lane.ep_return += float(reward[i])
            lane.ep_steps += 1
        checkpoint_now = []
        for i in ended:
            lane = lanes[i]
            if lane.active:
                _end_episode(lane, int(result.outcome[i]), lane.wall_before + elapsed())
                eps[i] = lane.epsilon
                bar.update(1)
            lane.ep_return, lane.ep_steps = 0.0, 0
            lane.ep_loss_start = (lane.loss_sum, lane.loss_count)
        envs.reset(ended)
        for i, lane in enumerate(lanes):
            if not lane.active:
                continue
            done = lane.finished()
            if i in ended or done:
                episode = lane.counters["episode"]
                if lane.selection.due(episode, last=done):
                    lane.selection.evaluate(q_net.lane(i), lane.cfg, episode, lane.counters["env_steps"])
                    F.log_selection(lane.logger, lane.selection.rows[-1])
                if (i in ended and episode % lane.cfg.checkpoint_every == 0) or done:
                    checkpoint_now.append(i)
        if checkpoint_now:
            # every active lane is checkpointed at the same env step, so a resumed run is one lockstep group
            for i, lane in enumerate(lanes):
                if lane.active:
                    save(lane, i)
            # the loop's time at this step, before any lane's figures and evaluation are made
            wall, cpu = elapsed(), time.process_time() - cpu_start
            for i in checkpoint_now:
                if lanes[i].finished():
                    lanes[i].active = False
                    lanes[i].summary = _finish(lanes[i], q_net.lane(i), lanes[i].wall_before + wall, cpu)
        if ended.size and progress:
            running = [lane for lane in lanes if lane.active] or lanes
            bar.set_postfix(
                success100=f"{np.mean([np.mean(_recent(lane)) for lane in running]):.2f}",
                eps=f"{np.mean([lane.epsilon for lane in running]):.3f}",
                steps_s=f"{sum(lane.counters['env_steps'] for lane in lanes) / max(elapsed(), 1e-9):.0f}",
                refresh=False,
            )
    bar.close()
    for lane in lanes:
        F.close_logger(lane.logger)
    return [lane.summary for lane in lanes]


def _recent(lane: Lane) -> list[int]:
    return [row["success"] for row in lane.log.rows[-100:]] or [0]


def _end_episode(lane: Lane, outcome: int, wall: float) -> None:
    """Log lane's finished episode (a row of log.csv and the TorchRL logger) and decay its epsilon (eq. 6)."""
    counted = lane.loss_count - lane.ep_loss_start[1]
    success = int(outcome == core.Outcome.SUCCESS)
    mean_loss = (lane.loss_sum - lane.ep_loss_start[0]) / counted if counted else math.nan
    row = dict(
        episode=lane.counters["episode"],
        **{"return": round(lane.ep_return, 4)},
        steps=lane.ep_steps,
        success=success,
        collision=int(np.isin(outcome, COLLISIONS)),
        timeout=int(outcome == core.Outcome.TIMEOUT),
        epsilon=lane.epsilon,
        mean_loss=mean_loss,
        env_steps=lane.counters["env_steps"],
    )
    lane.log.add(**row)
    F.log_episode(lane.logger, row, np.mean(_recent(lane)))
    lane.counters["episode"] += 1
    lane.epsilon = max(lane.cfg.eps_min, lane.epsilon * lane.cfg.eps_decay)  # eq. 6: the next episode's
    if lane.counters["episode"] % 100 == 0:  # wall clock is kept out of log.csv, which must reproduce
        lane.timeline.append([lane.counters["episode"], lane.counters["env_steps"], round(wall, 2)])


def _finish(lane: Lane, net: torch.nn.Module, wall: float, cpu: float) -> dict:
    """A finished lane's figures, greedy evaluation on the test maps and summary.json (as `train` writes them)."""
    from marl_nav.rl import plots

    cfg = lane.cfg
    if cfg.figures:
        plots.training_figures(lane.log.rows, lane.out)
    evaluation = evaluate_greedy(net, cfg) if cfg.eval_episodes else {}
    best_evaluation = {}
    if cfg.eval_episodes and lane.selection.best_payload is not None:
        best_evaluation = evaluate_greedy(load_model(lane.out / BEST_MODEL), cfg)
    counters = lane.counters
    counts = {"episodes": counters["episode"], "env_steps": counters["env_steps"], "updates": counters["updates"]}
    return write_summary(
        lane.out,
        counts,
        wall,  # of the lockstep process, all lanes together, until this lane ended
        cpu,  # CPU time of the loop in this process until this lane ended (all lanes)
        lane.log.rows,
        evaluation=evaluation,
        selection=lane.selection.summary(),
        evaluation_best=best_evaluation,
        timeline=lane.timeline,
        loop="lean",
    )
