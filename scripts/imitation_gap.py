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
- `escape`: the ensemble under a softened look-ahead: a next cell counts as unsafe for the escape
  only where the seen walkers' random-walk occupancy there (`walker_density`) exceeds each of
  `--thresholds` (0: the shipped look-ahead, decision for decision; above 1: the one-step shield).
- `task`: on the run's own training task at one walker speed (`--speed`), the frozen validation
  seeds (never the test seeds, and not the rounds' own episodes): the `imitate` planner under the
  look-ahead and under the one-step shield, the expert and the oracle; success of each, and the mean
  steps over the episodes all four solve.
- `symmetric`: the ensemble's log-probabilities averaged over the grid's 8 symmetries of each
  observation (`marl_nav.rl.symmetry`), under the look-ahead and under the one-step shield.

`--maps` names the maps of `sample`, `escape` and `symmetric` (shipped names or .toml paths).

    python scripts/imitation_gap.py agreement policies/checkpoints/imitate
    python scripts/imitation_gap.py paths policies/checkpoints/imitate --scenario C --episodes 150
    python scripts/imitation_gap.py sample policies/checkpoints/imitate --temperatures 0 0.5 1
    python scripts/imitation_gap.py escape policies/checkpoints/imitate --thresholds 0 0.1 0.2 2 --maps C D
    python scripts/imitation_gap.py symmetric policies/checkpoints/imitate --maps C D
    python scripts/imitation_gap.py task policies/checkpoints/imitate --episodes 1000 --speed 1
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from marl_nav import core
from marl_nav.evaluation import run_episodes
from marl_nav.evaluation.episodes import run_batched_episodes
from marl_nav.evaluation.seeds import eval_seeds, validation_seeds
from marl_nav.policies import obstacle_policy
from marl_nav.policies.ppo import load_actor
from marl_nav.policies.registry import make_planner
from marl_nav.policies.shield import BLOCKED, ESCAPE, STATIC, WALKERS, _cells, feature_speed, mask_logits
from marl_nav.rl import factories as F
from marl_nav.rl import train_imitate as T
from marl_nav.rl.config import TrainConfig
from marl_nav.rl.symmetry import N_SYMMETRIES, Symmetries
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


def play_maps(planner, act_batch, maps: list[str]) -> str:
    """`planner` playing `act_batch` instead of its own on each map, 1000 test seeds: success and steps."""
    planner.act_batch = act_batch
    cells = []
    for name in maps:
        ep = run_batched_episodes(load_scenario(name, **planner.scenario_overrides), planner, eval_seeds(1000))
        ok = ep.outcome == core.Outcome.SUCCESS
        cells.append(f"{name} {100 * ok.mean():.1f} % in {ep.steps[ok].mean():.2f} steps")
    return "; ".join(cells)


def sample(run: Path, temperatures: list[float], maps: list[str]) -> None:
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

        print(f"temperature {temperature:g}: " + play_maps(planner, act_batch, maps), flush=True)


def walker_density(window: np.ndarray, submoves: int) -> list[np.ndarray]:
    """(submoves + 1) arrays (B, S, S): the expected number of seen walkers on each window cell after
    0..submoves random-walk sub-moves (each uniform over right, left, up, down; a move into a static
    cell or out of the window stays; walkers do not block each other)."""
    free = window[:, STATIC] < 0.5
    density = (window[:, WALKERS] > 0.5).astype(np.float64)
    out = [density]
    # (source slice, target slice) of the window for each move along x (axis 1) or y (axis 2)
    moves = [
        ((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
        ((slice(None), slice(1, None)), (slice(None), slice(None, -1))),
        ((slice(None), slice(None), slice(None, -1)), (slice(None), slice(None), slice(1, None))),
        ((slice(None), slice(None), slice(1, None)), (slice(None), slice(None), slice(None, -1))),
    ]
    cans = []  # per move: where it leads to a free cell (the same at every sub-move)
    for src, dst in moves:
        can = np.zeros_like(free)
        can[src] = free[dst]
        cans.append(can)
    for _ in range(submoves):
        new = np.zeros_like(density)
        quarter = density / 4
        for (src, dst), can in zip(moves, cans, strict=True):
            new += np.where(can, 0.0, quarter)  # blocked: stays
            new[dst] += np.where(can, quarter, 0.0)[src]
        density = new
        out.append(density)
    return out


def soft_escape_risk(net, window: torch.Tensor, features: torch.Tensor, threshold: float) -> torch.Tensor:
    """The look-ahead's combined risk (`marl_nav.policies.shield`, depth 2) with its escape graded by
    density: a next cell counts as unsafe where the walkers' density after 2k sub-moves (or 2k - 1,
    for the parity of a random walk) exceeds `threshold`, instead of wherever a walker can reach it."""
    w = window.numpy()
    b, side = w.shape[0], w.shape[-1]
    one_step = net.risk(window, features, depth=1).numpy()
    k = np.broadcast_to(np.asarray(feature_speed(features, net.layout["features"])), (b,)).astype(np.int64)
    _, after, _ = _cells(side, core.action_deltas(net.layout["actions"]))
    density = np.stack(walker_density(w, 2 * int(k.max())), 1).reshape(b, -1, side * side)
    rows = np.arange(b)
    late = np.maximum(density[rows, 2 * k], density[rows, 2 * k - 1])[:, after.reshape(-1)]
    static = (w[:, STATIC] > 0.5).reshape(b, -1)[:, after.reshape(-1)]
    level = np.where(static, BLOCKED, (late > threshold).astype(np.int64)).reshape(b, *after.shape)
    return torch.from_numpy(one_step * ESCAPE + level.min(-1))


def escape(run: Path, thresholds: list[float], maps: list[str]) -> None:
    planner = make_planner("imitate", checkpoint=str(run))
    net = planner.net
    for threshold in thresholds:
        same = [0, 0]  # decisions equal to the shipped look-ahead's, decisions

        def act_batch(obs, threshold=threshold, same=same):
            with torch.no_grad():
                w, f = net.split(torch.from_numpy(np.asarray(obs, dtype=np.float32)))
                logits = net(w, f)
                action = mask_logits(logits, soft_escape_risk(net, w, f, threshold)).argmax(-1)
                same[0] += int((action == mask_logits(logits, net.risk(w, f, depth=2)).argmax(-1)).sum())
                same[1] += len(action)
            return action.numpy().astype(np.int64)

        cells = play_maps(planner, act_batch, maps)
        print(f"threshold {threshold:g}: {cells}; as the look-ahead on {same[0]} of {same[1]} decisions", flush=True)


def symmetric(run: Path, maps: list[str]) -> None:
    planner = make_planner("imitate", checkpoint=str(run))
    net = planner.net
    sym = Symmetries(net.layout, grid=load_scenario(maps[0]).width)
    for depth in (2, 1):

        def act_batch(obs, depth=depth):
            with torch.no_grad():
                o = torch.from_numpy(np.asarray(obs, dtype=np.float32))
                total = torch.zeros(len(o), net.layout["actions"])
                for g in range(N_SYMMETRIES):  # original action a is the mapped state's action actions[g, a]
                    mapped, _ = sym.apply(o, torch.zeros(len(o), dtype=torch.long), torch.full((len(o),), g))
                    total += net(*net.split(mapped)).clamp(min=-1e4).log_softmax(-1)[:, sym.actions[g]]
                w, f = net.split(o)
                return mask_logits(total, net.risk(w, f, depth=depth)).argmax(-1).numpy().astype(np.int64)

        print(
            f"8 symmetries, {'look-ahead' if depth == 2 else 'one-step shield'}: " + play_maps(planner, act_batch, maps)
        )


def task(run: Path, episodes: int, speed: int) -> None:
    cfg = TrainConfig.from_dict(json.loads((run / "config.json").read_text()))
    planner = make_planner("imitate", checkpoint=str(run))
    scenario = F.make_scenario(cfg).with_overrides(speed=speed, **planner.scenario_overrides)
    players = {
        "imitate, look-ahead": planner,
        "imitate, one-step shield": make_planner("imitate", checkpoint=str(run), shield_depth=1),
        "expert": T.make_expert(cfg),
        "oracle": make_planner("oracle"),
    }
    seeds = validation_seeds(episodes)
    results = {who: run_episodes(scenario, player, seeds) for who, player in players.items()}
    solved = np.all([r.outcome == core.Outcome.SUCCESS for r in results.values()], axis=0)
    print(f"{cfg.scenario} task at {speed}x, {episodes} validation seeds, {int(solved.sum())} solved by all four")
    for who, r in results.items():
        print(
            f"{who}: success {100 * np.mean(r.outcome == core.Outcome.SUCCESS):.1f} %, mean steps {r.steps[solved].mean():.2f}"
        )


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("what", choices=["agreement", "paths", "sample", "escape", "symmetric", "task"])
    p.add_argument("run", type=Path, help="a DAgger run directory (model-rR.pt, config.json)")
    p.add_argument("--episodes", type=int, default=60)
    p.add_argument("--round", type=int, default=9, help="agreement: the round whose seeds are played")
    p.add_argument("--scenario", default="C", help="paths: the map")
    p.add_argument("--temperatures", type=float, nargs="+", default=[0.0, 0.5, 1.0])
    p.add_argument("--thresholds", type=float, nargs="+", default=[0.0, 0.1, 0.2, 2.0], help="escape: densities")
    p.add_argument("--speed", type=int, default=1, help="task: the walkers' speed k")
    p.add_argument("--maps", nargs="+", default=list("ABCD"), help="sample, escape, symmetric: the maps")
    args = p.parse_args(argv)
    if args.what == "agreement":
        agreement(args.run, args.episodes, args.round)
    elif args.what == "paths":
        paths(args.run, args.scenario, args.episodes)
    elif args.what == "sample":
        sample(args.run, args.temperatures, args.maps)
    elif args.what == "escape":
        escape(args.run, args.thresholds, args.maps)
    elif args.what == "symmetric":
        symmetric(args.run, args.maps)
    else:
        task(args.run, args.episodes, args.speed)


if __name__ == "__main__":
    main()
