"""Training throughput of the paper protocol: env steps per second, one update per step.

Four loops train the same 8-128-64-4 DQN on `marl_nav.robot_env("train")` / NavEnv("train")
with the paper's hyper-parameters (replay 2000, batch 32, one gradient step per env step from
the 32nd transition, Adam 1e-3, gamma 0.95, epsilon 0.99 * 0.995 per episode), CPU, one torch
thread, for the same number of env steps:

- `torchrl`: our loop, `marl_nav.rl.train.train` with `--preset paper` (Collector over NavEnv,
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

Runs are interleaved (torchrl, eager, sb3, plain, torchrl, ...) so that changes of machine load hit all
alike; medians over runs of env steps per wall-clock second and per CPU second of the process
(the steadier figure on a shared machine) are printed with the ratios.

    python benchmarks/train_throughput.py                  # 3 runs of 3000 env steps each
    python benchmarks/train_throughput.py --breakdown      # and the CPU cost of each piece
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

TARGET_VS_SB3, TARGET_VS_PLAIN = 2.0, 0.8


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


def run_torchrl(n_steps: int, seed: int, compile: bool = True) -> tuple[int, float, float]:
    from marl_nav.rl import factories
    from marl_nav.rl.train import train

    cfg = preset(
        "paper",
        seed=seed,
        episodes=10**9,
        max_env_steps=n_steps,
        eval_episodes=0,
        checkpoint_every=10**9,
        select_every=0,
        compile=compile,
    )
    make_update = factories.make_update
    factories.make_update = _timing_first_update(make_update)
    try:
        with tempfile.TemporaryDirectory() as out:
            summary = train(cfg, out, progress=False)
    finally:
        factories.make_update = make_update
    return summary["env_steps"], summary["wall_seconds"], summary["cpu_seconds"]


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


CONTENDERS = {"torchrl": run_torchrl, "eager": run_torchrl_eager, "sb3": run_sb3, "plain": run_plain}


def breakdown(n: int = 1000) -> dict[str, float]:
    """CPU milliseconds per call of each piece of the TorchRL paper loop, in isolation."""
    from marl_nav.rl import factories as F

    cfg = preset("paper")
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
    parser.add_argument("--steps", type=int, default=3000, help="env steps per run (default 3000)")
    parser.add_argument("--runs", type=int, default=3, help="interleaved runs per contender (default 3)")
    parser.add_argument("--only", nargs="+", choices=list(CONTENDERS), default=list(CONTENDERS))
    parser.add_argument("--breakdown", action="store_true", help="also time each piece of the TorchRL loop")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    if args.breakdown:
        print("CPU ms per call, TorchRL paper loop pieces:")
        for name, ms in breakdown().items():
            print(f"  {name:45s} {ms:6.2f}")
    print(f"load average {os.getloadavg()[0]:.2f} (cores {os.cpu_count()}), {args.runs} runs x {args.steps} env steps")
    rates: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in args.only}
    compile_times: list[tuple[float, float]] = []
    for run in range(args.runs):
        for name in args.only:
            steps, wall, cpu = CONTENDERS[name](args.steps, seed=run)
            note = ""
            if name == "torchrl":
                # the rate of the loop itself: the first gradient step's compiling is reported apart
                first_wall, first_cpu = FIRST_UPDATE[-1]
                compile_times.append((first_wall, first_cpu))
                rates.setdefault("torchrl+compile", {"wall": [], "cpu": []})
                rates["torchrl+compile"]["wall"].append(steps / wall)
                rates["torchrl+compile"]["cpu"].append(steps / cpu)
                note = f" (with its {first_cpu:.1f} CPU s first update: {steps / cpu:.0f} per CPU s)"
                wall, cpu = wall - first_wall, cpu - first_cpu
            rates[name]["wall"].append(steps / wall)
            rates[name]["cpu"].append(steps / cpu)
            print(
                f"  run {run} {name:8s} {steps / wall:8.0f} steps/s wall, {steps / cpu:8.0f} per CPU s{note}",
                flush=True,
            )
    med = {name: {k: statistics.median(v) for k, v in r.items()} for name, r in rates.items()}
    print(f"\n{'loop':16s} {'steps/s (wall)':>15s} {'steps/CPU s':>12s}")
    for name, m in med.items():
        print(f"{name:16s} {m['wall']:15.0f} {m['cpu']:12.0f}")
    if compile_times:
        walls, cpus = zip(*compile_times, strict=True)
        print(
            f"torchrl first gradient step (compiling): median {statistics.median(walls):.1f} s wall, "
            f"{statistics.median(cpus):.1f} CPU s (each run starts from a fresh dynamo cache; "
            "inductor's on-disk cache is warm after the first run)"
        )
    for ours in ("torchrl", "torchrl+compile", "eager"):
        if ours not in med:
            continue
        for peer, target in (("sb3", TARGET_VS_SB3), ("plain", TARGET_VS_PLAIN)):
            if peer in med:
                wall = med[ours]["wall"] / med[peer]["wall"]
                cpu = med[ours]["cpu"] / med[peer]["cpu"]
                verdict = "met" if cpu >= target else "NOT met"
                print(f"{ours} / {peer}: {wall:.2f}x wall, {cpu:.2f}x CPU (target >= {target}x: {verdict})")
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
