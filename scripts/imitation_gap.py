"""How closely a DAgger run (`--preset imitate`) acts as its expert, and where its extra steps go.

Three measurements (docs/results.md, "What does not close the steps gap"):

- `agreement`: plays `--episodes` training-task episodes (seeds of round `--round`, which the run
  did not train on when it has fewer rounds) with the run's last actor driving as in training, and
  at every step asks two draws of the expert (the same state, two seeds of its own stream) and
  the actor; prints how often the two draws agree and how often the actor agrees with each.
- `paths`: on map `--scenario`, one episode per test seed for the `imitate` planner over the run,
  for its expert and for the oracle; over the seeds all three solve, the mean steps, how often the
  planner's action differs from what the expert would do in the planner's state, how often the
  look-ahead changed the actor's choice, and the histogram of steps beyond the oracle's.
- `sample`: the `imitate` planner's ensemble under its look-ahead, playing its argmax or a sample
  of its action probabilities at `--temperatures`, on maps A-D (1000 test seeds).

    python scripts/imitation_gap.py agreement policies/checkpoints/imitate
    python scripts/imitation_gap.py paths policies/checkpoints/imitate --scenario C --episodes 150
    python scripts/imitation_gap.py sample policies/checkpoints/imitate --temperatures 0 0.5 1
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from marl_nav import core
from marl_nav.evaluation.episodes import run_batched_episodes
from marl_nav.evaluation.seeds import eval_seeds
from marl_nav.policies import obstacle_policy
from marl_nav.policies.ppo import load_actor
from marl_nav.policies.registry import make_planner
from marl_nav.policies.shield import mask_logits
from marl_nav.rl import factories as F
from marl_nav.rl import train_imitate as T
from marl_nav.rl.config import TrainConfig
from marl_nav.scenario import load_scenario
from marl_nav.threads import single_threaded_torch


def agreement(run: Path, episodes: int, round_: int) -> None:
    cfg = TrainConfig.from_dict(json.loads((run / "config.json").read_text()))
    scenario = F.make_scenario(cfg)
    params, drive = scenario.params(), obstacle_policy(scenario.obstacle_policy)
    first, second = T.make_expert(cfg), T.make_expert(cfg)
    last = max(run.glob("model-r*.pt"), key=lambda p: int(p.stem.removeprefix("model-r")))
    net = load_actor(last)
    actor = T.driver(net, cfg)
    rows = []
    with single_threaded_torch():
        for seed in T.round_seeds(cfg, round_)[:episodes]:
            state = scenario.initial_state([int(seed)])
            first.reset(scenario, state, int(seed))
            second.reset(scenario, state, int(seed) + 777)  # another stream of sampled futures
            while True:
                robot_obs, obstacle_obs = core.observe(params, state)
                submoves = drive(obstacle_obs, state)
                a, b = int(first.act(robot_obs[0], state)), int(second.act(robot_obs[0], state))
                with torch.no_grad():
                    mine = int(net.forward_flat(torch.from_numpy(robot_obs[:1].astype(np.float32))).argmax(-1)[0])
                rows.append((a, b, mine))
                if core.step(params, state, actor.act_batch(robot_obs[:1]), submoves).outcome[0]:
                    break
    r = np.array(rows)
    print(f"{last}: {len(r)} states of {episodes} episodes (round {round_}'s seeds)")
    print(f"expert draw 1 = draw 2: {(r[:, 0] == r[:, 1]).mean():.3f}")
    print(f"actor = draw 1: {(r[:, 2] == r[:, 0]).mean():.3f}; actor = draw 2: {(r[:, 2] == r[:, 1]).mean():.3f}")


def paths(run: Path, name: str, episodes: int) -> None:
    planner = make_planner("imitate", checkpoint=str(run))
    expert = make_planner("hindsight", radius=planner.net.layout["window_radius"], unseen="uniform")
    scenario = load_scenario(name, **planner.scenario_overrides)
    params, drive = scenario.params(), obstacle_policy(scenario.obstacle_policy)
    results = {}
    for who, player in (("imitate", planner), ("expert", expert), ("oracle", make_planner("oracle"))):
        out = []
        for seed in eval_seeds(episodes):
            state = scenario.initial_state([int(seed)])
            player.reset(scenario, state, int(seed))
            if who == "imitate":
                expert.reset(scenario, scenario.initial_state([int(seed)]), int(seed))
            differs = vetoed = 0
            while True:
                robot_obs, obstacle_obs = core.observe(params, state)
                submoves = drive(obstacle_obs, state)
                if who == "imitate":
                    action = int(planner.act_batch(robot_obs[:1])[0])
                    with torch.no_grad():
                        w, f = planner.net.split(torch.from_numpy(robot_obs[:1].astype(np.float32)))
                        vetoed += int(planner.net(w, f).argmax(-1)[0]) != action
                    differs += int(expert.act(robot_obs[0], state)) != action
                else:
                    action = int(player.act(robot_obs[0], state))
                result = core.step(params, state, np.array([action]), submoves)
                if result.outcome[0] != core.Outcome.RUNNING:
                    break
            out.append((int(result.outcome[0]), int(state.t[0]), differs, vetoed))
        results[who] = np.array(out)
    solved = np.all([results[w][:, 0] == core.Outcome.SUCCESS for w in results], axis=0)
    print(f"{name}, {episodes} test seeds, {int(solved.sum())} solved by all three")
    for who, r in results.items():
        line = f"{who}: mean steps {r[solved, 1].mean():.2f}"
        if who == "imitate":
            line += f", differs from the expert on {r[solved, 2].mean():.2f}, look-ahead vetoed {r[solved, 3].mean():.2f} per episode"
        print(line)
    for who in ("imitate", "expert"):
        excess = results[who][solved, 1] - results["oracle"][solved, 1]
        print(
            f"{who} steps beyond the oracle's (0..19, 20+): {np.bincount(np.clip(excess, 0, 20), minlength=21).tolist()}"
        )


def sample(run: Path, temperatures: list[float]) -> None:
    planner = make_planner("imitate", checkpoint=str(run))
    net = planner.net
    for temperature in temperatures:
        generator = torch.Generator().manual_seed(0)

        def act_batch(obs, temperature=temperature, generator=generator):
            with torch.no_grad():
                w, f = net.split(torch.from_numpy(np.asarray(obs, dtype=np.float32)))
                logits = mask_logits(net(w, f), net.risk(w, f, depth=2))
                if temperature == 0:
                    return logits.argmax(-1).numpy().astype(np.int64)
                probs = (logits / temperature).softmax(-1)
                return torch.multinomial(probs, 1, generator=generator)[:, 0].numpy().astype(np.int64)

        planner.act_batch = act_batch
        cells = []
        for name in "ABCD":
            ep = run_batched_episodes(load_scenario(name, **planner.scenario_overrides), planner, eval_seeds(1000))
            ok = ep.outcome == core.Outcome.SUCCESS
            cells.append(f"{name} {100 * ok.mean():.1f} % in {ep.steps[ok].mean():.2f} steps")
        print(f"temperature {temperature:g}: " + "; ".join(cells))


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=["agreement", "paths", "sample"])
    p.add_argument("run", type=Path, help="a DAgger run directory (model-rR.pt, config.json)")
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--round", type=int, default=9, help="agreement: the round whose seeds are played")
    p.add_argument("--scenario", default="C", help="paths: the map")
    p.add_argument("--temperatures", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    args = p.parse_args(argv)
    if args.what == "agreement":
        agreement(args.run, args.episodes, args.round)
    elif args.what == "paths":
        paths(args.run, args.scenario, args.episodes)
    else:
        sample(args.run, args.temperatures)


if __name__ == "__main__":
    main()
