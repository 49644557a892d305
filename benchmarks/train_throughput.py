"""Training throughput of the paper protocol: env steps per second, one update per step.

The loops train the same 8-128-64-4 DQN on `marl_nav.robot_env("train")` / the `train` scenario
with the paper's hyper-parameters (replay 2000, batch 32, one gradient step per env step from
the 32nd transition, Adam 1e-3, gamma 0.95, epsilon 0.99 * 0.995 per episode), CPU, one torch
thread, for the same number of env steps:

- `lean`: the paper preset's loop, `marl_nav.rl.paper_loop` with one seed (the core stepped
  directly, StackedMLP, LazyTensorStorage written directly, DQNLoss compiled), timed without its
  first gradient step, which compiles (timed apart and printed; a full run pays it once);
- `lockstep`: the same loop with 10 seeds in lockstep (`--seeds 0-9`): `--steps` iterations, so
  10x the env steps, counted in aggregate; also without its compiling first step;
- `torchrl` (`--only torchrl` to include it): the Collector loop, `--loop collector` (Collector over NavEnv,
  QValueActor + EGreedyModule + obstacle module, TensorDictReplayBuffer, DQNLoss) and its
  default compiled gradient step (`TrainConfig.compile`). Its rate is given without the first
  gradient step, which compiles (timed apart and printed; a full run pays it once), and, as
  `torchrl+compile`, with it;
- `eager`: the same loop with `compile=False`;
- `sb3`: stable-baselines3 `DQN` on the Gymnasium view, buffer 2000, batch 32, train_freq 1,
  gradient_steps 1, learning_starts 32, net_arch [128, 64]. SB3 always has a target network;
  `target_update_interval=1` with `tau=1.0` copies the online weights into it after every
  step, so the target of each update is the current network: the paper's "no target network".
  (SB3's loss is Huber and it clips gradients at norm 10; neither changes the cost much.)
- `plain`: a minimal eager PyTorch act + update loop (numpy ring buffer, the same MLP, MSE,
  same-network target): the practical limit of eager PyTorch for this workload.

Runs are interleaved (lean, lockstep, sb3, plain, lean, ...) so that changes of machine load hit
all alike; medians over runs of env steps per wall-clock second and per CPU second of the process
(the steadier figure on a shared machine) are printed with the ratios against the targets:
lean >= 1.5x sb3 (or, if DQNLoss's own compiled update makes that impossible, >= 1.0x, with that
floor measured by `--floor`), lockstep >= 6x lean (aggregate env steps). The full-run targets
(one seed <= 3 min, ten seeds <= 10 min) are timed by the `marl-nav train` runs themselves
(docs/performance.md); the script prints what its rates project for a full run.

With the floor it also times, in isolation, the lean loop's other parts (env step and replay
write, mini-batch gather, acting, reset) for 1 and 10 lanes, and a reference update: the same
gradient step written as one compiled function without DQNLoss (checked against DQNLoss's
gradient before it is timed). From these it prints lower bounds: the CPU seconds a full run's
loop needs at least, and the lockstep / lean ratio the floors allow, with DQNLoss and with the
reference update.

    python benchmarks/train_throughput.py                  # 3 runs of 3000 env steps each, with --floor
    python benchmarks/train_throughput.py --runs 5         # the figures of docs/performance.md
    python benchmarks/train_throughput.py --breakdown --only torchrl   # the Collector loop, piece by piece
    python benchmarks/train_throughput.py --runs 1 --steps 300   # a quick look
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from dataclasses import replace

import numpy as np
import torch
from torch import nn

import marl_nav
from marl_nav.rl.config import preset

TARGET_VS_SB3, FALLBACK_VS_SB3, TARGET_LOCKSTEP = 1.5, 1.0, 6.0
LANES = 10  # seeds of the lockstep contender
FULL_RUN_STEPS = 110_000  # env steps of one full 3000-episode paper run (104-122 k measured)
FULL_RUN_STEPS_PER_EPISODE = FULL_RUN_STEPS / 3000  # mean episode length of a full run


FIRST_UPDATE: list[tuple[float, float]] = []  # (wall, CPU) seconds of each torchrl run's first gradient step


def _timing_first_update(make_update):
    """`F.make_update` whose update records how long its first call took (with compile: the compiling)."""

    def make(*args, **kwargs):
        update = make_update(*args, **kwargs)
        first = [True]

        def timed(sample):
            if not first[0]:
                return update(sample)
            first[0] = False
            wall, cpu = time.perf_counter(), time.process_time()
            out = update(sample)
            FIRST_UPDATE.append((time.perf_counter() - wall, time.process_time() - cpu))
            return out

        return timed

    return make


def _bench_config(n_steps: int, seed: int, **kw):
    return preset(
        "paper",
        seed=seed,
        episodes=10**9,
        max_env_steps=n_steps,
        eval_episodes=0,
        checkpoint_every=10**9,
        select_every=0,
        logger="none",
        **kw,
    )


def run_torchrl(n_steps: int, seed: int, compile: bool = True) -> tuple[int, float, float]:
    from marl_nav.rl import factories
    from marl_nav.rl.train import train

    cfg = _bench_config(n_steps, seed, compile=compile, loop="collector")
    make_update = factories.make_update
    factories.make_update = _timing_first_update(make_update)
    try:
        with tempfile.TemporaryDirectory() as out:
            summary = train(cfg, out, progress=False)
    finally:
        factories.make_update = make_update
    return summary["env_steps"], summary["wall_seconds"], summary["cpu_seconds"]


def run_lean(n_steps: int, seed: int, lanes: int = 1) -> tuple[int, float, float]:
    """The lean loop with `lanes` seeds (seed, seed + 1, ...) for `n_steps` iterations: lanes x n_steps env steps."""
    from pathlib import Path

    from marl_nav.rl import factories, paper_loop

    cfg = _bench_config(n_steps, seed)
    make_update = factories.make_update
    factories.make_update = _timing_first_update(make_update)
    try:
        with tempfile.TemporaryDirectory() as out:
            cfgs = [replace(cfg, seed=seed + i) for i in range(lanes)]
            summaries = paper_loop.run(cfgs, [Path(out) / f"seed-{c.seed}" for c in cfgs], progress=False)
    finally:
        factories.make_update = make_update
    # the training loop's own time (as `train` reports it): the last lane's end, figures left out
    return lanes * n_steps, max(s["wall_seconds"] for s in summaries), max(s["cpu_seconds"] for s in summaries)


def run_lockstep(n_steps: int, seed: int) -> tuple[int, float, float]:
    return run_lean(n_steps, seed * LANES, lanes=LANES)


def run_torchrl_eager(n_steps: int, seed: int) -> tuple[int, float, float]:
    return run_torchrl(n_steps, seed, compile=False)


def run_sb3(n_steps: int, seed: int) -> tuple[int, float, float]:
    from stable_baselines3 import DQN

    model = DQN(
        "MlpPolicy",
        marl_nav.robot_env("train"),
        learning_rate=1e-3,
        buffer_size=2000,
        learning_starts=32,
        batch_size=32,
        tau=1.0,
        gamma=0.95,
        train_freq=1,
        gradient_steps=1,
        target_update_interval=1,
        exploration_initial_eps=0.99,
        exploration_final_eps=0.01,
        exploration_fraction=0.5,
        policy_kwargs={"net_arch": [128, 64]},
        device="cpu",
        seed=seed,
        verbose=0,
    )
    start, cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=n_steps)
    return n_steps, time.perf_counter() - start, time.process_time() - cpu


def run_plain(n_steps: int, seed: int) -> tuple[int, float, float]:
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    env = marl_nav.robot_env("train")
    net = nn.Sequential(nn.Linear(8, 128), nn.ReLU(), nn.Linear(128, 64), nn.ReLU(), nn.Linear(64, 4))
    optimizer = torch.optim.Adam(net.parameters(), lr=1e-3)
    cap, batch, gamma = 2000, 32, 0.95
    obs_buf, next_buf = np.zeros((cap, 8), np.float32), np.zeros((cap, 8), np.float32)
    act_buf, rew_buf, term_buf = np.zeros(cap, np.int64), np.zeros(cap, np.float32), np.zeros(cap, np.float32)
    size = pos = 0
    eps = 0.99
    start, cpu = time.perf_counter(), time.process_time()
    obs, _ = env.reset(seed=seed)
    for _ in range(n_steps):
        if rng.random() < eps:
            action = int(rng.integers(4))
        else:
            with torch.no_grad():
                action = int(net(torch.from_numpy(obs)).argmax())
        next_obs, reward, terminated, truncated, _ = env.step(action)
        obs_buf[pos], act_buf[pos], rew_buf[pos], next_buf[pos], term_buf[pos] = (
            obs,
            action,
            reward,
            next_obs,
            terminated,
        )
        pos, size = (pos + 1) % cap, min(size + 1, cap)
        if size >= batch:
            idx = rng.integers(size, size=batch)
            o, a = torch.from_numpy(obs_buf[idx]), torch.from_numpy(act_buf[idx])
            r, o2, d = torch.from_numpy(rew_buf[idx]), torch.from_numpy(next_buf[idx]), torch.from_numpy(term_buf[idx])
            q = net(o).gather(1, a[:, None]).squeeze(1)
            with torch.no_grad():
                target = r + gamma * (1 - d) * net(o2).max(1).values  # eq. 8: the same network
            loss = nn.functional.mse_loss(q, target)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        if terminated or truncated:
            obs, _ = env.reset()
            eps = max(0.01, eps * 0.995)
        else:
            obs = next_obs
    return n_steps, time.perf_counter() - start, time.process_time() - cpu


CONTENDERS = {
    "lean": run_lean,
    "lockstep": run_lockstep,
    "sb3": run_sb3,
    "plain": run_plain,
    "torchrl": run_torchrl,
    "eager": run_torchrl_eager,
}
DEFAULT = ["lean", "lockstep", "sb3", "plain"]
COMPILED = ("lean", "lockstep", "torchrl")  # their first gradient step compiles: timed apart


def _sample(obs, action, reward, next_obs, terminated):
    """A mini-batch in the lean loop's layout, TensorDict [32, N]: obs / next_obs (32, N, 8), action,
    reward and terminated (32, N); done is terminated (no truncation)."""
    from tensordict import TensorDict

    flags = terminated[..., None]
    later = {"observation": next_obs, "reward": reward[..., None], "done": flags, "terminated": flags}
    return TensorDict({"robot": {"observation": obs, "action": action}, "next": {"robot": later}}, action.shape)


def update_floor(n: int = 300) -> dict[str, float]:
    """CPU ms per compiled gradient step in isolation (DQNLoss forward, backward, Adam), on random batches of 32."""
    from torch import nn
    from torchrl.modules import MultiAgentMLP

    from marl_nav.rl import factories as F
    from marl_nav.scenario import load_scenario

    cfg, scenario = preset("paper"), load_scenario("train")

    def batch(lanes: int | None):
        shape = (32, 1 if lanes is None else lanes)
        obs = torch.rand(*shape, 8)
        return _sample(
            obs, torch.randint(4, shape), torch.rand(shape), torch.rand_like(obs), torch.zeros(shape, dtype=bool)
        )

    def timed(loss, per_lane, lanes, skip_guards=True):
        optimizer = F.make_optimizer(cfg, loss)
        update = F.make_update(cfg, loss, optimizer, per_lane=per_lane, skip_guards=skip_guards)
        for _ in range(21):  # the first compiles; DQNLoss writes into its sample, so every call gets a fresh one
            update(batch(lanes))
        samples = [batch(lanes) for _ in range(n)]
        cpu = time.process_time()
        for s in samples:
            update(s)
        return 1000 * (time.process_time() - cpu) / n

    out = {}
    env = F.make_env(cfg, seed=0)
    out["DQNLoss, QValueActor(MLP), one network (the Collector loop's)"] = timed(
        F.make_loss(cfg, F.make_model(cfg, env)), False, None
    )
    for lanes in (1, LANES):
        q = F.make_stacked_q_network(cfg, list(range(lanes)), scenario)
        loss = F.make_loss(cfg, F.make_lane_actor(q), reduction="none")
        out[f"DQNLoss, StackedMLP, {lanes} lane(s) (the lean loop's)"] = timed(loss, True, lanes)
    for lanes in (1, LANES):
        net = MultiAgentMLP(
            8, 4, lanes, centralized=False, share_params=False, num_cells=[128, 64], activation_class=nn.ReLU
        )
        actor = F.q_value_actor(net, F.lane_action_spec(lanes))
        out[f"DQNLoss, MultiAgentMLP(share_params=False), {lanes} lane(s), guards checked"] = timed(
            F.make_loss(cfg, actor, reduction="none"),
            True,
            lanes,
            skip_guards=False,  # its vmap breaks the graph
        )
    return out


def fused_reference(lanes: int, n: int = 300) -> float:
    """CPU ms of the same gradient step for `lanes` lanes written as one compiled function, without DQNLoss.

    A reference, not a contender: the lanes' 8-128-64-4 MLPs as stacked weights (one batched
    matmul per layer, as `StackedMLP`), Q(s, a), the same-network target of eq. 8, MSE per lane,
    `torch.func.grad` and Adam written out, all in one `torch.compile(fullgraph=True)` graph,
    guards skipped after warm-up. It measures what the loop would gain by leaving TorchRL's loss,
    which the paper preset keeps (docs/performance.md).
    """
    from torch.func import grad

    sizes = [8, 128, 64, 4]
    params = {}
    for j, (i, o) in enumerate(zip(sizes, sizes[1:], strict=False)):
        params[f"w{j}"] = torch.randn(lanes, i, o) / i**0.5
        params[f"b{j}"] = torch.zeros(lanes, 1, o)
    moments = {k: (torch.zeros_like(v), torch.zeros_like(v)) for k, v in params.items()}
    count = torch.zeros(())

    def q(ps, x):  # x (lanes, batch, 8)
        for j in range(3):
            x = torch.baddbmm(ps[f"b{j}"], x, ps[f"w{j}"])
            x = torch.relu(x) if j < 2 else x
        return x

    def td_loss(ps, obs, action, reward, next_obs, terminated):
        chosen = q(ps, obs).gather(-1, action[..., None])[..., 0]
        target = reward + 0.95 * q(ps, next_obs).max(-1).values.detach() * ~terminated
        return ((chosen - target) ** 2).mean(-1).sum()  # the sum of the lanes' mean TD losses

    def step(*sample):
        grads = grad(td_loss)(params, *sample)
        count.add_(1)
        for k, g in grads.items():
            m, v = moments[k]
            m.mul_(0.9).add_(g, alpha=0.1)
            v.mul_(0.999).addcmul_(g, g, value=0.001)
            params[k].sub_(1e-3 * (m / (1 - 0.9**count)) / ((v / (1 - 0.999**count)).sqrt() + 1e-8))

    def batch():
        shape = (lanes, 32)
        return (
            torch.rand(*shape, 8),
            torch.randint(4, shape),
            torch.rand(shape),
            torch.rand(*shape, 8),
            torch.rand(shape) < 0.1,  # terminated
        )

    _check_reference(lanes, params, td_loss, batch())
    torch._dynamo.reset()
    compiled = torch.compile(step, fullgraph=True)
    for _ in range(21):
        compiled(*batch())
    samples = [batch() for _ in range(n)]
    with torch.compiler.set_stance(skip_guard_eval_unsafe=True):
        cpu = time.process_time()
        for s in samples:
            compiled(*s)
        return 1000 * (time.process_time() - cpu) / n


def _check_reference(lanes: int, params: dict, td_loss, sample) -> None:
    """The reference computes DQNLoss's gradient: from the same weights and mini-batch its
    `torch.func.grad` equals the gradient DQNLoss's backward leaves (to float rounding);
    refuses to time it otherwise."""
    from torch.func import grad

    from marl_nav.rl import factories as F
    from marl_nav.scenario import load_scenario

    cfg = preset("paper")
    q_net = F.make_stacked_q_network(cfg, list(range(lanes)), load_scenario("train"))
    loss = F.make_loss(cfg, F.make_lane_actor(q_net), reduction="none")
    with torch.no_grad():  # the stacked weights into the reference's layout: w (N, in, out), b (N, 1, out)
        for j in range(3):
            params[f"w{j}"].copy_(q_net.weights[j].transpose(1, 2))
            params[f"b{j}"].copy_(q_net.biases[j])
    F._lane_means(loss(_sample(*(x.transpose(0, 1) for x in sample)))["loss"]).sum().backward()  # (32, N, ...)
    grads = grad(td_loss)(params, *sample)
    for j in range(3):
        pairs = ((grads[f"w{j}"], q_net.weights[j].grad.transpose(1, 2)), (grads[f"b{j}"], q_net.biases[j].grad))
        if not all(torch.allclose(mine, theirs, rtol=1e-4, atol=1e-6) for mine, theirs in pairs):
            raise AssertionError(f"the reference's gradient of layer {j} is not DQNLoss's")


def loop_parts(lanes: int, n: int = 2000) -> dict[str, float]:
    """CPU ms of the lean loop's other parts, in isolation, for `lanes` lanes: per iteration,
    stepping the lanes' envs and writing the step's transitions, gathering a mini-batch per lane,
    acting (the stacked Q-network's greedy action); per ended episode, its env's reset."""
    from marl_nav.rl import factories as F
    from marl_nav.scenario import load_scenario

    cfg, scenario = preset("paper"), load_scenario("train")
    seeds = list(range(lanes))
    q_net = F.make_stacked_q_network(cfg, seeds, scenario)
    envs = F.make_lane_envs(cfg, seeds, [scenario] * lanes)
    replay = F.LaneReplay(F.make_lane_storage(cfg))
    rng = np.random.default_rng(0)
    lane_index = torch.arange(lanes)
    step_cpu = reset_cpu = 0.0
    resets = 0
    for i in range(n):  # random moves: episodes end (and reset) far more often than in training
        obs, action = envs.robot_obs, rng.integers(4, size=lanes)
        cpu = time.process_time()
        result = envs.step(action)
        replay.write(i % cfg.buffer_size, obs, action, envs.robot_obs, result)
        step_cpu += time.process_time() - cpu
        ended = np.flatnonzero(result.terminated | result.truncated)
        cpu = time.process_time()
        envs.reset(ended)
        reset_cpu += time.process_time() - cpu
        resets += ended.size
    out = {"env step + replay write (per iteration)": 1000 * step_cpu / n}

    def act():
        with torch.inference_mode():
            return q_net(torch.from_numpy(envs.robot_obs)[None])[0].argmax(-1).numpy()

    def gather():
        replay.sample(torch.randint(len(replay), (cfg.batch_size, lanes)), lane_index)

    for name, fn in (("mini-batch gather (per iteration)", gather), ("acting (per greedy iteration)", act)):
        fn()
        cpu = time.process_time()
        for _ in range(n):
            fn()
        out[name] = 1000 * (time.process_time() - cpu) / n
    out["env reset (per ended episode)"] = 1000 * reset_cpu / max(resets, 1)
    return out


def breakdown(n: int = 1000) -> dict[str, float]:
    """CPU milliseconds per call of each piece of the TorchRL paper loop, in isolation."""
    from marl_nav.rl import factories as F

    cfg = preset("paper", loop="collector")
    env = F.make_env(cfg, seed=0)
    actor = F.make_model(cfg, env)
    exploration = F.make_exploration(cfg, env)
    policy = F.make_policy(actor, exploration, F.make_obstacle_module(F.make_scenario(cfg)))
    loss_fn, buffer = F.make_loss(cfg, actor), F.make_replay_buffer(cfg)
    optimizer = F.make_optimizer(cfg, loss_fn)
    collector = F.make_collector(env, policy, cfg)
    batches = iter(collector)
    data = next(batches)
    for _ in range(cfg.batch_size):
        F.store(buffer, F.robot_transitions(data))
    eager = F.make_update(replace(cfg, compile=False), loss_fn, optimizer)
    compiled = F.make_update(cfg, loss_fn, optimizer)
    compiled(buffer.sample())  # compiles
    samples = [buffer.sample() for _ in range(n)]
    pieces = {
        "collector step (policy + env + bookkeeping)": lambda i: next(batches),
        "policy forward alone": lambda i: policy(data[:, 0].clone()),
        "robot_transitions (1 step)": lambda i: F.robot_transitions(data),
        "replay store (1 transition)": lambda i: F.store(buffer, F.robot_transitions(data)),
        "replay sample (32)": lambda i: buffer.sample(),
        "DQNLoss + backward + Adam, eager": lambda i: eager(samples[i]),
        "DQNLoss + backward + Adam, compiled": lambda i: compiled(samples[i]),
    }
    out = {}
    for name, fn in pieces.items():
        fn(0)
        cpu = time.process_time()
        for i in range(n):
            fn(i)
        out[name] = 1000 * (time.process_time() - cpu) / n
    collector.shutdown()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--steps", type=int, default=3000, help="env steps (lockstep: iterations) per run (default 3000)"
    )
    parser.add_argument("--runs", type=int, default=3, help="interleaved runs per contender (default 3)")
    parser.add_argument("--only", nargs="+", choices=list(CONTENDERS), default=DEFAULT)
    parser.add_argument("--breakdown", action="store_true", help="also time each piece of the Collector loop")
    parser.add_argument("--no-floor", action="store_true", help="skip timing the compiled updates in isolation")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    print(f"load average {_load()} (cores {os.cpu_count()}), {args.runs} runs x {args.steps} env steps")
    if args.breakdown:
        print("CPU ms per call, Collector paper loop pieces:")
        for name, ms in breakdown().items():
            print(f"  {name:45s} {ms:6.2f}")
    floor = {}
    if not args.no_floor:
        print("CPU ms per compiled gradient step in isolation (batch 32):")
        floor = update_floor()
        for name, ms in floor.items():
            print(f"  {name:62s} {ms:6.2f}")
        fused = {lanes: fused_reference(lanes) for lanes in (1, LANES)}
        for lanes, ms in fused.items():
            print(f"  {f'reference: the same step, {lanes} lane(s), one compiled function, no DQNLoss':62s} {ms:6.2f}")
        print("CPU ms per iteration of the lean loop's other parts in isolation (1 lane / 10 lanes):")
        parts = {lanes: loop_parts(lanes) for lanes in (1, LANES)}
        for name in parts[1]:
            print(f"  {name:62s} {parts[1][name]:6.2f} / {parts[LANES][name]:6.2f}")
    rates: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in args.only}
    compile_times: dict[str, list[tuple[float, float]]] = {}
    for run in range(args.runs):
        for name in args.only:
            before = len(FIRST_UPDATE)
            steps, wall, cpu = CONTENDERS[name](args.steps, seed=run)
            note = ""
            if name in COMPILED:
                # the rate of the loop itself: the first gradient step's compiling is reported apart
                first_wall, first_cpu = FIRST_UPDATE[before] if len(FIRST_UPDATE) > before else (0.0, 0.0)
                compile_times.setdefault(name, []).append((first_wall, first_cpu))
                note = f" (with its {first_cpu:.1f} CPU s first update: {steps / cpu:.0f} per CPU s)"
                wall, cpu = wall - first_wall, cpu - first_cpu
            rates[name]["wall"].append(steps / wall)
            rates[name]["cpu"].append(steps / cpu)
            print(
                f"  run {run} {name:8s} {steps / wall:8.0f} steps/s wall, {steps / cpu:8.0f} per CPU s{note}  "
                f"(load {_load()})",
                flush=True,
            )
    med = {name: {k: statistics.median(v) for k, v in r.items()} for name, r in rates.items()}
    print(f"\n{'loop':16s} {'steps/s (wall)':>15s} {'steps/CPU s':>12s}")
    for name, m in med.items():
        print(f"{name:16s} {m['wall']:15.0f} {m['cpu']:12.0f}")
    for name, times in compile_times.items():
        walls, cpus = zip(*times, strict=True)
        print(
            f"{name} first gradient step (compiling): median {statistics.median(walls):.1f} s wall, "
            f"{statistics.median(cpus):.1f} CPU s (a fresh dynamo cache each run; inductor's on-disk cache warm after the first)"
        )

    def ratio(a: str, b: str) -> tuple[float, float] | None:
        if a in med and b in med:
            return med[a]["wall"] / med[b]["wall"], med[a]["cpu"] / med[b]["cpu"]
        return None

    print()
    if r := ratio("lean", "sb3"):
        # The 1.0x fallback applies only where DQNLoss's best compiled update, measured in this
        # run (--floor), leaves no room for 1.5x: a loop doing nothing else would be below it.
        ceiling = 1000 / min(floor.values()) / med["sb3"]["cpu"] if floor else None
        if r[1] >= TARGET_VS_SB3:
            verdict = f"met at {TARGET_VS_SB3}x"
        elif ceiling is None:
            verdict = f"NOT met at {TARGET_VS_SB3}x (the {FALLBACK_VS_SB3}x fallback needs the floor: drop --no-floor)"
        elif ceiling < TARGET_VS_SB3:
            met = "met" if r[1] >= FALLBACK_VS_SB3 else "NOT met"
            verdict = f"{met} at the {FALLBACK_VS_SB3}x fallback, DQNLoss's floor allowing at most {ceiling:.2f}x"
        else:
            verdict = (
                f"NOT met at {TARGET_VS_SB3}x; DQNLoss's floor allows {ceiling:.2f}x, so the fallback does not apply"
            )
        print(f"lean / sb3: {r[0]:.2f}x wall, {r[1]:.2f}x CPU (target >= {TARGET_VS_SB3}x: {verdict})")
        if ceiling is not None:
            print(f"  DQNLoss's best compiled update alone costs {min(floor.values()):.2f} CPU ms: even a loop doing "
                  f"nothing else runs at most {ceiling:.2f}x sb3")  # fmt: skip
    if r := ratio("lockstep", "lean"):
        verdict = "met" if r[1] >= TARGET_LOCKSTEP else "NOT met"
        print(f"lockstep ({LANES} seeds, aggregate) / lean: {r[0]:.2f}x wall, {r[1]:.2f}x CPU "
              f"(target >= {TARGET_LOCKSTEP}x: {verdict})")  # fmt: skip
    for a, b in (("lean", "plain"), ("torchrl", "sb3"), ("eager", "sb3")):
        if r := ratio(a, b):
            print(f"{a} / {b}: {r[0]:.2f}x wall, {r[1]:.2f}x CPU")
    if floor:
        # Lower bounds from the parts' floors: every iteration pays at least its update, its
        # envs' step and write and its gather, each as cheap as alone; every episode its reset.
        # Acting is left out (the share of greedy steps varies with epsilon): the bounds hold anyway.
        stacked = {lanes: floor[f"DQNLoss, StackedMLP, {lanes} lane(s) (the lean loop's)"] for lanes in (1, LANES)}

        def per_iteration(lanes: int, update_ms: float) -> float:
            p = parts[lanes]
            resets = lanes / FULL_RUN_STEPS_PER_EPISODE * p["env reset (per ended episode)"]
            return (
                update_ms
                + p["env step + replay write (per iteration)"]
                + p["mini-batch gather (per iteration)"]
                + resets
            )

        one, ref = per_iteration(1, stacked[1]), per_iteration(1, fused[1])
        print(f"a full single-seed run (~{FULL_RUN_STEPS} steps and updates) costs at least "
              f"{FULL_RUN_STEPS * one / 1000:.0f} CPU s of loop with DQNLoss ({one:.2f} ms per step, the update "
              f"{stacked[1]:.2f}); with the one-function reference update {FULL_RUN_STEPS * ref / 1000:.0f} CPU s "
              "(target: 180 s of wall clock, selection and evaluation included)")  # fmt: skip
        ten, ten_ref = per_iteration(LANES, stacked[LANES]), per_iteration(LANES, fused[LANES])
        print(f"lockstep ({LANES} seeds) costs at least {ten:.2f} CPU ms per iteration with DQNLoss (the update "
              f"{stacked[LANES]:.2f}), {ten_ref:.2f} with the reference update: at these floors "
              f"{LANES * one / ten:.2f}x / {LANES * ref / ten_ref:.2f}x one lane's (target {TARGET_LOCKSTEP}x)")  # fmt: skip
        if "lean" in med:
            print(
                f"  and at most {LANES * 1000 / ten / med['lean']['cpu']:.2f}x this run's measured lean rate with DQNLoss"
            )
    for name, seeds in (("lean", 1), ("lockstep", LANES)):
        if name in med:
            projected = FULL_RUN_STEPS * seeds / med[name]["cpu"]
            print(f"{name}: {seeds} full run(s) of ~{FULL_RUN_STEPS} env steps each project to {projected:.0f} CPU s "
                  "of training loop (selection and evaluation not included)")  # fmt: skip
    print(f"load average {_load()} at the end")
    return 0


def _load() -> str:
    return "/".join(f"{v:.2f}" for v in os.getloadavg())


if __name__ == "__main__":
    raise SystemExit(main())
