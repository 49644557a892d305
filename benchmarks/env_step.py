"""Environment steps per second: marl-nav against MiniGrid, and the batched core at several B.

Every contender runs the same harness: uniform random actions drawn with numpy (in blocks, so
that sampling costs little beside a step), finished episodes reset at once (auto-reset), a fixed wall-clock budget per run, contenders interleaved run by run so
that a change of machine load hits all of them alike, and the median of the runs reported, as
env-steps per wall-clock second and per CPU second of the process (steadier on a shared machine).

Contenders:
- `minigrid`: `gymnasium.make("MiniGrid-Dynamic-Obstacles-16x16-v0")`, the peer (one env).
- `pettingzoo/sampled`: `marl_nav.parallel_env(scenario)`; the harness samples the robot's and
  every obstacle's action with numpy each step (the actions dict a MARL trainer passes).
- `pettingzoo/scripted`: the same env, the harness samples the robot's action only; the obstacles
  are left out of the actions dict, so the scenario's obstacle policy (RandomWalk) drives them.
- `pettingzoo/local5`: as `pettingzoo/scripted` with the robot beyond the paper,
  `actions=5, observation="local"` (wait, and the egocentric window of docs/env-spec.md section 10).
- `core/B=n`: `marl_nav.core.step` + `observe` on n environments, `RandomWalk` on the obstacle
  observations, finished environments replaced via `Scenario.initial_state` and `core.assign`.
  One env-step is one environment advanced by one robot step.

    python benchmarks/env_step.py                 # 5 runs of 1 s per contender
    python benchmarks/env_step.py --runs 1 --seconds 0.1   # a quick look
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

import marl_nav
from marl_nav import core
from marl_nav.policies import RandomWalk

MINIGRID_ID = "MiniGrid-Dynamic-Obstacles-16x16-v0"
TARGET_VS_MINIGRID = 5.0  # the PettingZoo env must step at least this many times faster
TARGET_CORE_4096 = 1_000_000  # env-steps/s of the batched core at B = 4096


def measure(step: Callable[[], int], seconds: float) -> tuple[float, float]:
    """Env-steps per wall-clock second and per CPU second of this process, over a wall-clock budget.

    `step` returns the env-steps it made. On a shared machine the CPU-second rate is the steadier
    of the two: it does not count the time other processes held the core.
    """
    steps, start, cpu_start = 0, time.perf_counter(), time.process_time()
    deadline = start + seconds
    while True:
        for _ in range(16):  # check the clock every few calls, not every call
            steps += step()
        now = time.perf_counter()
        if now >= deadline:
            return steps / (now - start), steps / max(time.process_time() - cpu_start, 1e-9)


class RandomActions:
    """Uniform random actions of a given shape, drawn with numpy in blocks (cheap per step)."""

    def __init__(self, rng: np.random.Generator, n: int, shape: tuple[int, ...] = (), block: int = 4096):
        self.rng, self.n, self.shape, self.block = rng, n, shape, block
        self.buffer, self.i = None, block

    def __call__(self):
        if self.i == self.block:
            self.buffer = self.rng.integers(0, self.n, size=(self.block, *self.shape))
            self.buffer = self.buffer.tolist() if not self.shape else self.buffer
            self.i = 0
        self.i += 1
        return self.buffer[self.i - 1]


def minigrid_stepper(seed: int) -> Callable[[], int]:
    import gymnasium
    import minigrid  # noqa: F401  (registers the MiniGrid ids)

    env = gymnasium.make(MINIGRID_ID)
    env.reset(seed=seed)
    action = RandomActions(np.random.default_rng(seed), int(env.action_space.n))

    def step() -> int:
        _, _, terminated, truncated, _ = env.step(action())
        if terminated or truncated:
            env.reset()
        return 1

    return step


def pettingzoo_stepper(scenario: str, seed: int, sample_obstacles: bool, **overrides) -> Callable[[], int]:
    env = marl_nav.parallel_env(scenario, **overrides)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    names, k = env.obstacle_names, env.scenario.speed
    robot_action = RandomActions(rng, int(env.action_space("robot").n))
    obstacle_actions = RandomActions(rng, core.N_SUBMOVES, (len(names), k))

    def step() -> int:
        actions = {"robot": robot_action()}
        if sample_obstacles:  # one (k,) row of sub-moves per obstacle agent
            actions |= dict(zip(names, obstacle_actions(), strict=True))
        env.step(actions)
        if not env.agents:
            env.reset()
        return 1

    return step


def core_stepper(scenario_name: str, batch: int, seed: int) -> Callable[[], int]:
    scenario = marl_nav.load_scenario(scenario_name)
    params = scenario.params()
    walk = RandomWalk()
    robot_actions = RandomActions(np.random.default_rng(seed), core.N_ROBOT_ACTIONS, (batch,), block=64)
    next_seed = seed + batch  # episode seeds seed, seed + 1, ... in the order episodes start
    state = scenario.initial_state(np.arange(seed, next_seed))
    _, obstacle_obs = core.observe(params, state)

    def step() -> int:
        nonlocal next_seed, obstacle_obs
        result = core.step(params, state, robot_actions(), walk(obstacle_obs))
        done = result.terminated | result.truncated
        n_done = int(done.sum())
        if n_done:
            core.assign(state, done, scenario.initial_state(np.arange(next_seed, next_seed + n_done)))
            next_seed += n_done
        _, obstacle_obs = core.observe(params, state)
        return batch

    return step


def main(argv: list[str] | None = None) -> dict[str, float]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="interleaved runs per contender (median reported)")
    parser.add_argument("--seconds", type=float, default=1.0, help="wall-clock budget of one run")
    parser.add_argument("--scenario", default="D", help="marl-nav scenario of the PettingZoo env and the core")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024, 4096], help="core batch sizes B")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.runs < 1 or args.seconds <= 0:
        parser.error("--runs must be >= 1 and --seconds > 0")

    steppers = {
        "minigrid": minigrid_stepper(args.seed),
        "pettingzoo/sampled": pettingzoo_stepper(args.scenario, args.seed, sample_obstacles=True),
        "pettingzoo/scripted": pettingzoo_stepper(args.scenario, args.seed, sample_obstacles=False),
        "pettingzoo/local5": pettingzoo_stepper(
            args.scenario, args.seed, sample_obstacles=False, actions=5, observation="local"
        ),
    } | {f"core/B={b}": core_stepper(args.scenario, b, args.seed) for b in args.batch_sizes}
    for step in steppers.values():  # warm-up: numba kernels load from cache or compile here
        measure(step, 0.05)

    load_before = os.getloadavg()
    wall: dict[str, list[float]] = {name: [] for name in steppers}
    cpu: dict[str, list[float]] = {name: [] for name in steppers}
    for _ in range(args.runs):
        for name, step in steppers.items():
            wall_rate, cpu_rate = measure(step, args.seconds)
            wall[name].append(wall_rate)
            cpu[name].append(cpu_rate)
    load_after = os.getloadavg()
    median = {name: statistics.median(r) for name, r in wall.items()}
    median_cpu = {name: statistics.median(r) for name, r in cpu.items()}

    print(f"scenario {args.scenario}, {args.runs} interleaved runs of {args.seconds:g} s each, medians")
    print(
        f"load average (1, 5, 15 min) before {fmt_load(load_before)}, after {fmt_load(load_after)}, {os.cpu_count()} CPUs"
    )
    print(
        f"{'contender':<22}{'steps/s':>12}{'min':>12}{'max':>12}{'vs minigrid':>13}{'steps/CPU-s':>14}{'vs minigrid':>13}"
    )
    for name, r in wall.items():
        ratio, ratio_cpu = median[name] / median["minigrid"], median_cpu[name] / median_cpu["minigrid"]
        print(
            f"{name:<22}{median[name]:>12,.0f}{min(r):>12,.0f}{max(r):>12,.0f}{ratio:>12.1f}x"
            f"{median_cpu[name]:>14,.0f}{ratio_cpu:>12.1f}x"
        )
    print()
    for name in ("pettingzoo/sampled", "pettingzoo/scripted", "pettingzoo/local5"):
        ratio, ratio_cpu = median[name] / median["minigrid"], median_cpu[name] / median_cpu["minigrid"]
        verdict = "met" if ratio >= TARGET_VS_MINIGRID else "MISSED"
        print(
            f"target {name} >= {TARGET_VS_MINIGRID:g}x minigrid: {ratio:.1f}x ({ratio_cpu:.1f}x per CPU-s), {verdict}"
        )
    if 4096 in args.batch_sizes:
        rate, rate_cpu = median["core/B=4096"], median_cpu["core/B=4096"]
        verdict = "met" if rate >= TARGET_CORE_4096 else "MISSED"
        print(
            f"target core/B=4096 >= {TARGET_CORE_4096:,} env-steps/s: {rate:,.0f} ({rate_cpu:,.0f} per CPU-s), {verdict}"
        )
    return median


def fmt_load(load: tuple[float, float, float]) -> str:
    return ", ".join(f"{v:.2f}" for v in load)


if __name__ == "__main__":
    main()
