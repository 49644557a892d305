"""Checkpoints of a training run, written atomically and read with `torch.load(weights_only=True)`.

Two files per run directory:
- `checkpoint.pt`: everything `--resume` needs: the loss module's parameters (online and target
  network), the Adam state, the replay buffer (storage, write cursor, priorities), epsilon, the
  episode / env-step / gradient-step counters (and each env's count of finished episodes, from
  which its episode-seed chain is replayed), and the torch and numpy global RNG states.
- `model.pt`: the Q-network's weights alone (an MLP state dict with its layer sizes): what the
  `dqn` planner loads and what we ship in `policies/checkpoints/`.

Both hold only tensors, numbers, strings, lists and dicts, so loading never runs pickled code.
A missing, truncated or mismatched file raises a one-line error naming the file and the problem.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict

from marl_nav.models import (
    CHECKPOINT,
    CHECKPOINT_FORMAT,
    MODEL,
    VERSION,
    CheckpointError,
    atomic_torch_save,
    check_format,
    model_from_payload,
    model_payload,
    torch_load,
)
from marl_nav.rl.config import TrainConfig

# Fields a resumed run may change; any other difference makes the checkpoint a mismatch.
RESUMABLE_CHANGES = {
    "episodes",
    "max_env_steps",
    "checkpoint_every",
    "eval_episodes",
    "eval_scenarios",
    "threads",
    "logger",
    "figures",
}


# ---------------------------------------------------------------------------------------------
# full training state


def fast_forward_env(env, episodes_per_env: list[int]) -> None:
    """Advance each env's episode-seed chain past its finished episodes, with public resets only.

    Env i's next reset then draws the seed of its episode number `episodes_per_env[i]`: the
    episode it was playing at the checkpoint, which is replayed from its start (at an episode
    boundary, as with one env, nothing is replayed and the resumed run is exact).
    """
    counts = np.asarray(episodes_per_env, dtype=np.int64)
    if counts.shape != (env.batch_size.numel(),):
        raise CheckpointError(f"checkpoint holds {counts.size} envs, the config makes {env.batch_size.numel()}")
    # The first reset of an env always starts every env, so an env of a batch that had finished
    # no episode skips one seed: it plays another episode than it would have (batched runs only).
    for k in range(int(counts.max(initial=0))):
        mask = torch.from_numpy(counts > k).reshape(*env.batch_size, 1)
        env.reset(TensorDict({"_reset": mask}, batch_size=env.batch_size) if k else None)


def _buffer_state(buffer) -> dict:
    """`buffer.state_dict()` with a prioritized sampler's segment trees (C++ objects, which
    `weights_only` loading refuses) replaced by tensors of their values."""
    state = buffer.state_dict()
    sampler = state.get("_sampler")
    if isinstance(sampler, dict) and "_sum_tree" in sampler:
        index = np.arange(buffer.sampler._max_capacity)
        sampler = dict(sampler)
        sampler["_sum_tree"] = torch.as_tensor(np.asarray(buffer.sampler._sum_tree[index]))
        sampler["_min_tree"] = torch.as_tensor(np.asarray(buffer.sampler._min_tree[index]))
        state["_sampler"] = sampler
    return state


def _load_buffer_state(buffer, state: dict) -> None:
    sampler = state.get("_sampler")
    if not (isinstance(sampler, dict) and isinstance(sampler.get("_sum_tree"), torch.Tensor)):
        buffer.load_state_dict(state)
        return
    trees = sampler["_sum_tree"].numpy(), sampler["_min_tree"].numpy()
    own = buffer.sampler.state_dict()  # fresh trees of the right capacity
    buffer.load_state_dict(dict(state, _sampler=dict(sampler, _sum_tree=own["_sum_tree"], _min_tree=own["_min_tree"])))
    index = np.arange(len(trees[0]))
    buffer.sampler._sum_tree[index] = trees[0]
    buffer.sampler._min_tree[index] = trees[1]


def save_checkpoint(
    out, cfg, q_net, loss_fn, optimizer, buffer, env, epsilon, counters, wall_seconds, selection=None
) -> None:
    """Write checkpoint.pt and model.pt into the run directory `out`, each atomically
    (`selection`: the state of `marl_nav.rl.selection.Selection`, kept for a resume)."""
    out = Path(out)
    np_state = np.random.get_state()
    state = {
        "format": CHECKPOINT_FORMAT,
        "version": VERSION,
        "config": cfg.to_json(),
        "epsilon": float(epsilon),
        "counters": dict(counters),
        "wall_seconds": float(wall_seconds),
        "loss_module": loss_fn.state_dict(),
        "optimizer": optimizer.state_dict(),
        "replay_buffer": _buffer_state(buffer),
        "rng": {
            "torch": torch.get_rng_state(),
            "numpy": [np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]],
        },
        "model": model_payload(q_net),
        "selection": selection or {},
    }
    atomic_torch_save(state, out / CHECKPOINT)
    atomic_torch_save(state["model"], out / MODEL)


def load_checkpoint(path: str | Path, cfg: TrainConfig) -> dict:
    """Read and check a checkpoint.pt (of either loop) against the config of the run resuming it."""
    path = Path(path)
    state = torch_load(path, "checkpoint")
    check_format(state, path, CHECKPOINT_FORMAT, ("config", "counters"))
    loop = state.get("loop", "collector")
    if loop != cfg.loop:
        raise CheckpointError(f"{path}: written by the {loop} loop, the config asks for the {cfg.loop} loop")
    required = LANE_KEYS if loop == "lean" else COLLECTOR_KEYS
    missing = [k for k in required if k not in state]
    if missing:
        raise CheckpointError(f"{path}: missing entries {', '.join(missing)}")
    counters = {"episode", "env_steps", "updates", "update_credit"} | (
        {"env_episodes"} if loop == "collector" else set()
    )
    missing = counters - set(state["counters"])
    if missing:
        raise CheckpointError(f"{path}: counters lack {', '.join(sorted(missing))} (written by an older version?)")
    check_config(state, path, cfg, RESUMABLE_CHANGES)
    return state


COLLECTOR_KEYS = ("config", "epsilon", "counters", "loss_module", "optimizer", "replay_buffer", "rng", "model")


def check_config(state: dict, path: Path, cfg, resumable: set[str]) -> None:
    """Refuse a checkpoint whose saved config differs from `cfg` in a field outside `resumable`."""
    saved = type(cfg).from_dict(json.loads(state["config"]), str(path))
    diffs = [
        f"{name}={getattr(saved, name)!r} (now {getattr(cfg, name)!r})"
        for name in saved.__dataclass_fields__
        if name not in resumable and getattr(saved, name) != getattr(cfg, name)
    ]
    if diffs:
        raise CheckpointError(f"{path}: written with a different config: {', '.join(diffs)}")


def restore_training(state: dict, loss_fn, optimizer, buffer, env) -> None:
    """Load parameters, optimizer, replay buffer and env seed chains saved by `save_checkpoint`."""
    loss_fn.load_state_dict(state["loss_module"])
    optimizer.load_state_dict(state["optimizer"])
    _load_buffer_state(buffer, state["replay_buffer"])
    fast_forward_env(env, state["counters"]["env_episodes"])


def restore_rng(state: dict) -> None:
    torch.set_rng_state(state["rng"]["torch"])
    name, keys, *rest = state["rng"]["numpy"]
    np.random.set_state((name, keys.numpy().astype(np.uint32), *rest))


# ---------------------------------------------------------------------------------------------
# the lean loop's lanes (marl_nav.rl.paper_loop): one checkpoint.pt per lane folder

LANE_KEYS = ("config", "loop", "counters", "epsilon", "model", "optimizer", "replay", "rng", "env", "episode")


def save_lane_checkpoint(lane, i, q_net, optimizer, storage, cursor, envs, wall_seconds) -> None:
    """Write lane i's checkpoint.pt and model.pt into its folder, each atomically.

    It holds what a single run of that seed needs to continue: its network and its slice of the
    Adam state (step count, moments), its replay column with the shared write cursor, its
    generator, its env (the core state of its running episode and how many episodes its seed
    chain has started), its running episode's sums, its log position and selection state.
    """
    params = list(q_net.parameters())
    moments = {"step": None, "exp_avg": [], "exp_avg_sq": []}
    for p in params:
        st = optimizer.state.get(p)
        if st:
            moments["step"] = float(st["step"])
            moments["exp_avg"].append(st["exp_avg"][i].clone())
            moments["exp_avg_sq"].append(st["exp_avg_sq"][i].clone())
    n = len(storage)
    column = storage.get(slice(0, n))[:, i].to_dict() if n else {}
    env_state = {f: torch.from_numpy(np.array(getattr(envs.state, f)[i])) for f in _STATE_FIELDS}
    env_state["key"] = env_state["key"].view(torch.int64)  # uint64 as its bits
    counters = dict(lane.counters)
    state = {
        "format": CHECKPOINT_FORMAT,
        "version": VERSION,
        "loop": "lean",
        "config": lane.cfg.to_json(),
        "finished": lane.finished(),
        "epsilon": float(lane.epsilon),
        "counters": counters,
        "wall_seconds": float(wall_seconds),
        "model": model_payload(q_net.lane(i)),
        "optimizer": moments,
        "replay": {"len": n, "cursor": int(cursor), "data": column},
        "rng": lane.generator.get_state(),
        "env": {"state": env_state, "started": int(envs.chains.started[i])},
        "episode": {
            "return": float(lane.ep_return),
            "steps": int(lane.ep_steps),
            "loss_start": [float(lane.ep_loss_start[0]), int(lane.ep_loss_start[1])],
            "loss": [float(lane.loss_sum), int(lane.loss_count)],
        },
        "timeline": list(lane.timeline),
        "selection": lane.selection.state_dict(),
    }
    atomic_torch_save(state, lane.out / CHECKPOINT)
    atomic_torch_save(state["model"], lane.out / MODEL)


_STATE_FIELDS = ("walls", "goal", "robot", "obstacles", "key", "t", "speed")  # speed: absent in older files


def restore_lanes(states, lanes, q_net, optimizer, storage, scenarios, obstacle_policy):
    """Load every lane's checkpoint into the stacked network, the Adam state, the replay storage
    and the lanes' bookkeeping; returns their envs, continuing each lane's running episode."""
    from marl_nav.rl.env import LaneEnvs
    from marl_nav.rl.runlog import EpisodeLog

    steps = {s["counters"]["env_steps"] for s in states}
    if len(steps) != 1:
        raise CheckpointError(f"lanes checkpointed at different env steps {sorted(steps)} cannot run in lockstep")
    for i, (state, lane) in enumerate(zip(states, lanes, strict=True)):
        q_net.set_lane(i, model_from_payload(state["model"], lane.out / CHECKPOINT))
        lane.counters = dict(state["counters"])
        lane.epsilon = float(state["epsilon"])
        lane.generator.set_state(state["rng"])
        episode = state["episode"]
        lane.ep_return, lane.ep_steps = episode["return"], episode["steps"]
        lane.ep_loss_start = (episode["loss_start"][0], episode["loss_start"][1])
        lane.loss_sum, lane.loss_count = episode["loss"][0], episode["loss"][1]
        lane.wall_before = float(state["wall_seconds"])
        lane.timeline = [list(t) for t in state.get("timeline", [])]
        lane.log.rows = EpisodeLog.read(lane.out / "log.csv")[: lane.counters["episode"]]
    # Adam: one step count for all lanes (they update together), stacked moments
    params = list(q_net.parameters())
    moments = [s["optimizer"] for s in states]
    if moments[0]["step"] is not None:
        for j, p in enumerate(params):
            optimizer.state[p] = {
                "step": torch.tensor(moments[0]["step"], dtype=torch.float32),
                "exp_avg": torch.stack([m["exp_avg"][j] for m in moments]),
                "exp_avg_sq": torch.stack([m["exp_avg_sq"][j] for m in moments]),
            }
    n = states[0]["replay"]["len"]
    if n:
        columns = [TensorDict(s["replay"]["data"], batch_size=[n]) for s in states]
        storage.set(torch.arange(n), torch.stack(columns, 1))
    env_states = [s["env"]["state"] for s in states]
    fields = {f: np.stack([e[f].numpy() for e in env_states]) for f in _STATE_FIELDS if f in env_states[0]}
    fields["key"] = fields["key"].view(np.uint64)
    from marl_nav.core import State

    return LaneEnvs(
        scenarios,
        [lane.cfg.seed for lane in lanes],
        obstacle_policy or None,
        started=[s["env"]["started"] for s in states],
        state=State(**fields),
    )
