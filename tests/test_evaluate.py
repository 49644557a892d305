"""The evaluation harness: seeds, the two episode loops, clearance, summaries and result files."""

import csv
import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from marl_nav import core
from marl_nav.evaluation import (
    EVAL_SEED_BASE,
    Cell,
    CellSpec,
    Episodes,
    cell_specs,
    eval_seeds,
    evaluate,
    run_batched_episodes,
    run_planner_episodes,
    summarize,
    summarize_all,
    write_results,
)
from marl_nav.policies import RandomPlanner
from marl_nav.scenario import load_scenario, parse_scenario


class StaircaseSeeker:
    """Deterministic from the observation alone: toward the goal, the axis with the larger gap,
    sidestepping a beam that reads an adjacent obstacle. Has both interfaces, so both loops can run it."""

    def reset(self, scenario, state, seed):
        pass

    def act_batch(self, obs):
        dx, dy = obs[:, 2] - obs[:, 0], obs[:, 3] - obs[:, 1]
        up_blocked, right_blocked = obs[:, 4] < 0.34, obs[:, 6] < 0.34
        prefer_x = (dx >= dy) & ~right_blocked | up_blocked
        return np.where(prefer_x & (dx > 0), 0, np.where(dy > 0, 2, 0))

    def act(self, observation, state):
        return int(self.act_batch(observation[None])[0])


def test_eval_seeds_are_frozen_and_bounded():
    assert eval_seeds(3).tolist() == [1_000_000, 1_000_001, 1_000_002]
    assert eval_seeds(1000)[-1] == EVAL_SEED_BASE + 999
    with pytest.raises(ValueError, match="episodes must be in"):
        eval_seeds(0)


def test_batched_loop_equals_the_per_episode_loop():
    """The DQN's batched loop and the classical planners' loop play the same episodes."""
    seeds = eval_seeds(60)
    for name, speed in (("B", 1), ("D", 3)):
        scenario = load_scenario(name, speed=speed)
        one = run_planner_episodes(scenario, StaircaseSeeker(), seeds)
        batch = run_batched_episodes(scenario, StaircaseSeeker(), seeds)
        np.testing.assert_array_equal(one.outcome, batch.outcome)
        np.testing.assert_array_equal(one.steps, batch.steps)
        np.testing.assert_array_equal(one.min_clearance, batch.min_clearance)
        # and it is not a trivial agreement: the episodes end in more than one way
        assert len(set(one.outcome.tolist())) >= 2


def test_episode_loop_matches_run_episode():
    """The lean loop is the PettingZoo env's episode, outcome and length, seed for seed."""
    from marl_nav import parallel_env, run_episode

    scenario = load_scenario("C")
    seeds = eval_seeds(15)
    lean = run_planner_episodes(scenario, StaircaseSeeker(), seeds, record=True)
    env = parallel_env("C")
    for i, seed in enumerate(seeds):
        ep = run_episode(env, StaircaseSeeker(), int(seed))
        assert ep.steps == lean.steps[i]
        assert ep.outcome == core.Outcome(int(lean.outcome[i])).name.lower()
        np.testing.assert_array_equal(np.array(ep.robot_path), lean.paths[i])


TINY = """
name = "tiny"
map = '''
......
S..o.G
'''
[obstacles]
policy = "stationary"
"""


def test_min_clearance_on_a_hand_built_state():
    scenario = parse_scenario(TINY)

    class Right:
        def reset(self, *a):
            pass

        def act(self, obs, state):
            return int(core.Action.RIGHT)

    class Detour:  # up, right x5, down onto the goal: passes right over the obstacle at (3, 0)
        moves = [2, 0, 0, 0, 0, 0, 3]

        def reset(self, *a):
            self.t = 0

        def act(self, obs, state):
            self.t += 1
            return self.moves[self.t - 1]

    hit = run_planner_episodes(scenario, Right(), [0])
    assert hit.outcome[0] == core.Outcome.COLLISION_DYNAMIC and hit.steps[0] == 3
    assert hit.min_clearance[0] == 0.0
    safe = run_planner_episodes(scenario, Detour(), [0])
    assert safe.outcome[0] == core.Outcome.SUCCESS and safe.steps[0] == 7
    assert safe.min_clearance[0] == 1.0  # at (3, 1), right above the obstacle


def test_rates_are_consistent_on_a_tiny_evaluation():
    specs = cell_specs(["A", "C"], [RandomPlanner, StaircaseSeeker], speeds=[1, 2])
    cells = evaluate(specs, episodes=25, workers=1, progress=False)
    assert [(c.scenario, c.speed) for c in cells][:4] == [("A", 1), ("A", 1), ("A", 2), ("A", 2)]
    for s in summarize_all(cells):
        n = s["episodes"]
        assert n == 25
        assert s["success"]["k"] + s["collision"]["k"] + s["timeout"]["k"] == n
        assert sum(s["collision_kinds"].values()) == s["collision"]["k"]
        for key in ("success", "collision", "timeout"):
            r = s[key]
            assert r["rate"] == r["k"] / n and r["lo"] <= r["rate"] <= r["hi"]
        if s["success"]["k"]:
            assert s["steps"]["lo"] <= s["steps"]["mean"] <= s["steps"]["hi"]
            assert s["steps"]["n"] == s["success"]["k"]
        else:
            assert np.isnan(s["steps"]["mean"])
        assert s["plan_ms_per_step"] > 0
    # the same evaluation again gives the same episodes (seeded end to end)
    again = evaluate(specs, episodes=25, workers=1, progress=False)
    for a, b in zip(cells, again, strict=True):
        np.testing.assert_array_equal(a.episodes.outcome, b.episodes.outcome)


def test_worker_pool_equals_in_process():
    specs = cell_specs(["B"], ["random"], speeds=[1, 4])
    inline = evaluate(specs, episodes=150, workers=1, progress=False)
    pooled = evaluate(specs, episodes=150, workers=2, progress=False)  # 150: two chunks per cell
    for a, b in zip(inline, pooled, strict=True):
        np.testing.assert_array_equal(a.episodes.seeds, b.episodes.seeds)
        np.testing.assert_array_equal(a.episodes.outcome, b.episodes.outcome)
        np.testing.assert_array_equal(a.episodes.steps, b.episodes.steps)


@dataclass(frozen=True)
class _Constant:
    """A planner factory named "constant" whose planner always takes `action`."""

    action: int
    name = "constant"

    def __call__(self):
        planner = RandomPlanner()
        planner.act = lambda observation, state=None: self.action
        return planner


def test_two_factories_of_one_name_are_two_planners():
    # a worker keeps the planners it built; two runs' networks share a name but not their weights
    scenario = load_scenario("A")
    right, up = evaluate([CellSpec(scenario, _Constant(0)), CellSpec(scenario, _Constant(2))], 5, 1, False)
    assert right.planner == up.planner == "constant"
    assert not np.array_equal(right.episodes.steps, up.episodes.steps)


def _cell(planner, outcome, steps, clearance=None):
    n = len(outcome)
    eps = Episodes(
        seeds=eval_seeds(n),
        outcome=np.array(outcome, dtype=np.int8),
        steps=np.array(steps),
        min_clearance=np.array(clearance if clearance is not None else [1.0] * n),
        plan_seconds=0.004,
    )
    return Cell("X", planner, 1, eps)


def test_summary_numbers_and_the_oracle_ratio():
    S, C, T = core.Outcome.SUCCESS, core.Outcome.COLLISION_DYNAMIC, core.Outcome.TIMEOUT
    oracle = _cell("oracle", [S, S, S, C], [28, 30, 40, 7])
    planner = _cell("dwa", [S, S, C, S], [28, 60, 12, 50], clearance=[2.0, 1.0, 0.0, 3.0])
    s = summarize(planner, oracle)
    assert (s["success"]["k"], s["collision"]["k"], s["timeout"]["k"]) == (3, 1, 0)
    assert s["steps"]["mean"] == pytest.approx((28 + 60 + 50) / 3)
    # both solved seeds 0 and 1: ratios 28/28 and 30/60
    assert s["oracle_ratio"]["mean"] == pytest.approx(0.75) and s["oracle_ratio"]["n"] == 2
    assert s["oracle_success"]["k"] == 3
    assert s["min_clearance"]["mean"] == pytest.approx(1.5)
    assert s["plan_ms_per_step"] == pytest.approx(1000 * 0.004 / (28 + 60 + 12 + 50))
    assert summarize(_cell("oracle", [T], [200]))["timeout"]["k"] == 1
    other = Cell(
        "X", "oracle", 1, Episodes(eval_seeds(4) + 7, oracle.episodes.outcome, oracle.episodes.steps, np.ones(4))
    )
    with pytest.raises(ValueError, match="other seeds"):
        summarize(planner, other)


def test_results_are_written_as_json_and_csv(tmp_path):
    cells = evaluate(cell_specs(["A"], [StaircaseSeeker]), episodes=12, workers=1, progress=False)
    summaries = summarize_all(cells)
    paths = write_results(tmp_path, "table1", summaries, cells, {"episodes per cell": 12})
    assert [p.name for p in paths] == ["table1.json", "table1.csv"]
    doc = json.loads(paths[0].read_text())
    assert doc["meta"]["episodes per cell"] == 12
    assert doc["cells"][0]["success"]["k"] == summaries[0]["success"]["k"]
    assert len(doc["episodes"][0]["outcome"]) == 12
    rows = list(csv.DictReader(paths[1].open()))
    assert len(rows) == 1 and rows[0]["scenario"] == "A" and int(rows[0]["episodes"]) == 12
    assert float(rows[0]["success"]) == summaries[0]["success"]["rate"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["table1.csv", "table1.json"]  # no temp files left


def _training_seeds(seed: int, num_envs: int, episodes: int) -> np.ndarray:
    """Every episode seed a NavEnv(seed, batch_size=[num_envs]) plays in `episodes` episodes per env,
    by the chain its docstring specifies (env i + 1 seeded by seed_generator of env i's seed; each
    env's first episode has its own seed, later ones are drawn from gymnasium's np_random of it)."""
    from gymnasium.utils import seeding
    from torchrl._utils import seed_generator

    chain = [seed]
    for _ in range(num_envs - 1):
        chain.append(int(seed_generator(chain[-1])))
    seeds = []
    for s in chain:
        rng = seeding.np_random(s)[0]
        seeds += [s, *rng.integers(2**62, size=episodes - 1).tolist()]
    return np.array(seeds, dtype=np.int64)


def test_training_seeds_are_disjoint_from_the_test_seeds():
    from marl_nav.evaluation import (
        EVAL_SEED_LIMIT,
        UNSEEN_LAYOUTS,
        UNSEEN_SEED_BASE,
        VALIDATION_SEED_BASE,
        VALIDATION_SEED_LIMIT,
    )
    from marl_nav.rl import NavEnv
    from marl_nav.rl.config import preset

    # the replica of the seed chain is NavEnv's own, reset after reset
    env = NavEnv("train", batch_size=[3], seed=0)
    played = []
    for _ in range(4):
        env.reset()
        played.append(env.episode_seed.copy())
    np.testing.assert_array_equal(np.array(played).T.ravel(), _training_seeds(0, 3, 4))

    lo, hi = EVAL_SEED_BASE, EVAL_SEED_BASE + EVAL_SEED_LIMIT
    for name in ("paper", "improved"):
        cfg = preset(name)
        for seed in range(5):  # the shipped checkpoint is paper-s0; seeds 0-4 cover the seed studies
            seeds = _training_seeds(seed, cfg.num_envs, cfg.episodes)
            assert not ((seeds >= lo) & (seeds < hi)).any(), (name, seed)
            # nor the validation seeds of snapshot selection, nor the unseen suite's generated layouts
            for base, limit in ((VALIDATION_SEED_BASE, VALIDATION_SEED_LIMIT), (UNSEEN_SEED_BASE, UNSEEN_LAYOUTS)):
                assert not ((seeds >= base) & (seeds < base + limit)).any(), (name, seed, base)


def _mask_timing(name: str, text: str) -> str:
    """Result files with the one measured (machine-dependent) value, plan_ms_per_step, blanked."""
    if name.endswith(".json"):
        return re.sub(r'"plan_ms_per_step": [^,\n]*', '"plan_ms_per_step": null', text)
    return "\n".join(line.rsplit(",", 1)[0] + ",-" for line in text.splitlines()) + "\n"


def test_result_files_are_byte_identical_to_the_stored_reference(tmp_path):
    # tests/data/evaluation was written before the harness was split into marl_nav.evaluation's
    # modules (same cells, seeds and planners); a change of behaviour or format shows up here
    specs = cell_specs(["A", "C"], ["astar", "dwa", "oracle", "random", "dqn"], speeds=[1, 3])
    cells = evaluate(specs, episodes=30, workers=1, progress=False)
    write_results(tmp_path, "cell", summarize_all(cells), cells, meta={"what": "reference"})
    reference = Path(__file__).parent / "data" / "evaluation"
    for name in ("cell.json", "cell.csv"):
        assert _mask_timing(name, (tmp_path / name).read_text()) == (reference / name).read_text(), name
