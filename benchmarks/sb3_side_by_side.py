"""Stable-Baselines3's PPO (and DQN) beside `marl-nav train --preset ppo`: the same task, budget and test seeds.

`train` trains SB3 on the Gymnasium view `marl_nav.robot_env` of the preset's training scenario
with the preset's scenario settings (`marl_nav.rl.factories.scenario_overrides`: local window,
goal field, speed entry, 5 actions and the preset's `scenario_overrides`), for the preset's
`max_env_steps`. SB3's PPO gets the preset's hyper-parameters where SB3 has the same knob
(envs, rollout steps, minibatch, epochs, learning rate, gamma, GAE lambda, clip range, entropy and
value coefficients, gradient clipping, actor and critic MLPs with Tanh); DQN gets SB3's defaults
with the same MLP and budget. One torch thread, like the marl-nav trainer. It writes
`model.zip` and `summary.json` (wall and CPU seconds of `learn`, the load average before and
after: the machine is shared, so wall clock depends on the other jobs).

`evaluate` plays planners on the frozen test seeds of the evaluation harness
(`marl_nav.evaluation.evaluate`, 1000 seeds per cell by default): maps A-D at 1x, map B at
speeds 1-6, the unseen suite at 1x (`suite_specs("unseen")`: the hand-made maps and the
generated layouts), every scenario with the preset's observation settings. A planner is
`ppo:RUN` (the `ppo` planner on a run directory), `sb3:RUN` (an SB3 model.zip acting
deterministically, through `SB3Planner`) or any registered planner name.

    python benchmarks/sb3_side_by_side.py train --algo ppo --seed 0 --out runs/sb3-ppo-s0
    python benchmarks/sb3_side_by_side.py train --algo dqn --seed 0 --out runs/sb3-dqn-s0
    python benchmarks/sb3_side_by_side.py evaluate ppo:policies/checkpoints/ppo sb3:runs/sb3-ppo-s0 --out runs/side.json
    python benchmarks/sb3_side_by_side.py evaluate ppo:runs/ppo-s1 --cells maps --out runs/ppo-s1-maps.json
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np
import torch

from marl_nav.rl import factories as F
from marl_nav.rl.config import preset


def task(args):
    """The ppo preset's config (with --scenario-overrides replaced if given) and its scenario settings."""
    cfg = preset("ppo", seed=args.seed)
    return cfg, F.scenario_overrides(cfg)


def train(args) -> None:
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.env_util import make_vec_env

    import marl_nav

    torch.set_num_threads(1)
    cfg, overrides = task(args)
    steps = args.steps or cfg.max_env_steps
    n_envs = cfg.num_envs if args.algo == "ppo" else 1
    env = make_vec_env(lambda: marl_nav.robot_env(cfg.scenario, **overrides), n_envs=n_envs, seed=cfg.seed)
    if args.algo == "ppo":
        model = PPO(
            "MlpPolicy", env, n_steps=cfg.rollout_steps, batch_size=cfg.minibatch_size, n_epochs=cfg.epochs,
            learning_rate=cfg.lr, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_epsilon,
            ent_coef=cfg.entropy_coeff, vf_coef=cfg.critic_coeff, max_grad_norm=cfg.max_grad_norm,
            policy_kwargs={"net_arch": {"pi": list(cfg.hidden), "vf": list(cfg.hidden)}, "activation_fn": torch.nn.Tanh},
            seed=cfg.seed, device="cpu", verbose=0,
        )  # fmt: skip
    else:
        model = DQN(
            "MlpPolicy", env, gamma=cfg.gamma, policy_kwargs={"net_arch": list(cfg.hidden)}, seed=cfg.seed,
            device="cpu", verbose=0,
        )  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    wall, cpu = time.perf_counter(), time.process_time()
    model.learn(total_timesteps=steps, progress_bar=False)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    model.save(out / "model.zip")
    summary = {
        "algo": args.algo, "seed": cfg.seed, "env_steps": int(model.num_timesteps), "n_envs": n_envs,
        "scenario": cfg.scenario, "scenario_overrides": overrides, "wall_seconds": round(wall, 1),
        "cpu_seconds": round(cpu, 1), "load_average_before": load_before, "load_average_after": os.getloadavg(),
    }  # fmt: skip
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary))


class SB3Planner:
    """An SB3 model as a batched planner: `act_batch(obs (B, D)) -> (B,)`, deterministic actions."""

    name = "sb3"

    def __init__(self, path: str):
        from stable_baselines3 import DQN, PPO

        path = Path(path)
        path = path / "model.zip" if path.is_dir() else path
        algo = json.loads((path.parent / "summary.json").read_text())["algo"]
        self.model = {"ppo": PPO, "dqn": DQN}[algo].load(path, device="cpu")

    def act_batch(self, observations: np.ndarray) -> np.ndarray:
        return np.asarray(self.model.predict(observations, deterministic=True)[0], dtype=np.int64)


def planner_spec(text: str):
    """'ppo:RUN' -> ("ppo", {checkpoint}), 'sb3:RUN' -> (factory, {path}), a name -> (name, {})."""
    kind, sep, path = text.partition(":")
    if not sep:
        return text, {}, text
    if kind == "ppo":
        return "ppo", {"checkpoint": path}, text
    if kind == "sb3":

        def sb3(path=path):
            return SB3Planner(path)

        sb3.__name__ = text
        return sb3, {}, text
    raise ValueError(f"planner {text!r}: must be NAME, ppo:RUN or sb3:RUN")


def evaluate(args) -> None:
    from marl_nav.evaluation import evaluate as run_cells
    from marl_nav.evaluation.cells import cell_specs
    from marl_nav.evaluation.suites import suite_specs
    from marl_nav.stats import wilson_interval

    torch.set_num_threads(1)
    _, overrides = task(args)
    overrides = {k: v for k, v in overrides.items() if k not in ("speed", "n_obstacles", "random_start_goal")}
    rows = []
    for text in args.planners:
        planner, kwargs, label = planner_spec(text)
        options = {planner if isinstance(planner, str) else label: kwargs}
        specs = []
        if "maps" in args.cells:
            specs += cell_specs(["A", "B", "C", "D"], [planner], [1], options, overrides=overrides)
        if "speeds" in args.cells:
            specs += cell_specs(["B"], [planner], range(2, 7), options, overrides=overrides)
        if "unseen" in args.cells:
            specs += suite_specs("unseen", [planner], args.episodes, planner_kwargs=options, overrides=overrides)
        for cell in run_cells(specs, args.episodes, workers=1, desc=label):
            success = cell.episodes.outcome == 1
            lo, hi = wilson_interval(int(success.sum()), len(success))
            row = {
                "planner": label, "scenario": cell.scenario, "speed": cell.speed, "episodes": len(success),
                "success": round(float(success.mean()), 4), "ci95": [round(lo, 4), round(hi, 4)],
                "mean_steps": round(float(cell.episodes.steps[success].mean()), 2) if success.any() else None,
            }  # fmt: skip
            rows.append(row)
            print(json.dumps(row))
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=2))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="train SB3 on the ppo preset's task and budget")
    t.add_argument("--algo", choices=["ppo", "dqn"], default="ppo")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--steps", type=int, default=0, help="env steps (0: the preset's max_env_steps)")
    t.add_argument("--out", required=True)
    t.set_defaults(func=train)
    e = sub.add_parser("evaluate", help="success on the test seeds: A-D, B at 1x-6x, the unseen suite")
    e.add_argument("planners", nargs="+", help="ppo:RUN, sb3:RUN or a registered planner name")
    e.add_argument("--episodes", type=int, default=1000)
    e.add_argument(
        "--cells",
        nargs="+",
        choices=["maps", "speeds", "unseen"],
        default=["maps", "speeds", "unseen"],
        help="maps: A-D at 1x; speeds: B at 2x-6x; unseen: the unseen suite at 1x",
    )
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", default="")
    e.set_defaults(func=evaluate)
    args = p.parse_args()
    args.func(args)


if __name__ == "__main__":
    main()
