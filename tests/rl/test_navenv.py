"""The native batched TorchRL env `NavEnv` against the PettingZoo env it must reproduce."""

import re
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule, TensorDictSequential
from torchrl._utils import seed_generator
from torchrl.envs import PettingZooWrapper, SerialEnv
from torchrl.envs.utils import check_env_specs
from torchrl.modules import MLP, EGreedyModule, QValueActor

import marl_nav
from marl_nav.core import Outcome
from marl_nav.policies import Chase, RandomWalk
from marl_nav.rl import NavEnv
from marl_nav.rl.modules import (
    ObstacleMLP,
    direct_writes,
    load_module,
    make_policy,
    obstacle_module,
    save_obstacle_policy,
)
from marl_nav.scenario import parse_scenario

pytestmark = pytest.mark.filterwarnings("error")

# Robot actions biased to the goal (right, up), so episodes end in every way: success, each
# collision and, with a short max_steps, timeout.
ACTION_P = [0.35, 0.15, 0.35, 0.15]


def action_table(n_envs: int, n_steps: int, seed: int = 0, n_actions: int = 4) -> np.ndarray:
    # with a larger action set, the extra actions (wait, diagonals) share a fifth of the mass
    extra = n_actions - 4
    p = ACTION_P if not extra else [0.8 * q for q in ACTION_P] + [0.2 / extra] * extra
    return np.random.default_rng(seed).choice(n_actions, size=(n_envs, n_steps), p=p)


class TableActor(TensorDictModule):
    """The robot's actor: at the n-th call, env i plays `table[i, n]` (every env steps each call)."""

    def __init__(self, table: np.ndarray):
        self.table, self.calls = torch.as_tensor(table), 0

        def act(obs):
            action = self.table[:, self.calls].reshape(obs.shape[:-1])
            self.calls += 1
            return action

        super().__init__(act, in_keys=[("robot", "observation")], out_keys=[("robot", "action")])


def env_seeds(seed: int, n: int) -> list[int]:
    """The documented seeding: env 0 gets `seed`, env i + 1 gets seed_generator(seed of env i)."""
    seeds = [seed]
    while len(seeds) < n:
        seeds.append(seed_generator(seeds[-1]))
    return seeds


def pettingzoo_run(scenario, seed: int, table: np.ndarray, **overrides) -> dict:
    """One env of the PettingZoo view over `len(table)` steps (robot actions), reset when its episode ends.

    The first episode has `seed`, later ones the env's own draws (`reset()` without a seed);
    the obstacles are left to the scenario's policy (random walk).
    """
    env = marl_nav.parallel_env(scenario, **overrides)
    rows = {key: [] for key in ("robot_obs", "obstacle_obs", "reward", "terminated", "truncated", "outcome")}
    rows.update(next_robot_obs=[], next_obstacle_obs=[], episode_seed=[])
    obs, _ = env.reset(seed=seed)
    for action in table:
        rows["episode_seed"].append(env.sim.seed)
        rows["robot_obs"].append(obs["robot"])
        rows["obstacle_obs"].append(np.stack([obs[a] for a in env.obstacle_names]))
        obs, rewards, terms, truncs, infos = env.step({"robot": int(action)})
        rows["reward"].append(rewards["robot"])
        rows["terminated"].append(terms["robot"])
        rows["truncated"].append(truncs["robot"])
        rows["outcome"].append(int(infos["robot"]["outcome"]))
        rows["next_robot_obs"].append(obs["robot"])
        rows["next_obstacle_obs"].append(np.stack([obs[a] for a in env.obstacle_names]))
        if not env.agents:
            obs, _ = env.reset()
    return {key: np.array(value) for key, value in rows.items()}


@pytest.mark.parametrize(
    ("scenario", "batch", "overrides"),
    [
        ("A", 1, {"max_steps": 12}),
        ("A", 3, {"max_steps": 12}),
        ("train", 3, {}),
        ("C", 3, {"speed": 3}),
        ("D", 2, {"diagonals": True}),
        ("B", 2, {"actions": 5, "collision": "end", "speed": 2}),
        ("C", 2, {"actions": 8}),
        ("A", 2, {"actions": 9, "collision": "enter", "max_steps": 20}),
        ("train", 2, {"observation": "local", "observe_goal_field": True, "map_noise": 0.2, "actions": 5}),
        ("C", 2, {"lidar_noise": 0.3, "speed": 2}),
    ],
)
def test_same_trajectories_as_the_pettingzoo_env(scenario, batch, overrides):
    """Step for step, over several episodes per env (auto-reset), with the obstacles' module."""
    n_steps, seed = 80, 11
    table = action_table(batch, n_steps, n_actions=overrides.get("actions", 4))
    env = NavEnv(scenario, batch_size=[batch], seed=seed, **overrides)
    policy = make_policy(TableActor(table), "random_walk")
    data = env.rollout(n_steps, policy, break_when_any_done=False)
    assert data.batch_size == (batch, n_steps)
    n_episodes = 0
    for i, env_seed in enumerate(env_seeds(seed, batch)):
        ref = pettingzoo_run(scenario, env_seed, table[i], **overrides)
        row = data[i]
        np.testing.assert_array_equal(row["robot", "observation"][:, 0].numpy(), ref["robot_obs"])
        np.testing.assert_array_equal(row["obstacle", "observation"].numpy(), ref["obstacle_obs"])
        np.testing.assert_array_equal(row["robot", "action"][:, 0].numpy(), table[i])
        np.testing.assert_array_equal(row["next", "robot", "reward"][:, 0, 0].numpy(), ref["reward"].astype(np.float32))
        np.testing.assert_array_equal(row["next", "terminated"][:, 0].numpy(), ref["terminated"])
        np.testing.assert_array_equal(row["next", "truncated"][:, 0].numpy(), ref["truncated"])
        np.testing.assert_array_equal(row["next", "done"][:, 0].numpy(), ref["terminated"] | ref["truncated"])
        for group in ("robot", "obstacle"):
            np.testing.assert_array_equal(
                row["next", group, "done"].numpy(),
                np.broadcast_to(row["next", "done"][:, None].numpy(), row["next", group, "done"].shape),
            )
        np.testing.assert_array_equal(row["next", "robot", "info", "outcome"][:, 0].numpy(), ref["outcome"])
        np.testing.assert_array_equal(row["next", "robot", "observation"][:, 0].numpy(), ref["next_robot_obs"])
        np.testing.assert_array_equal(row["next", "obstacle", "observation"].numpy(), ref["next_obstacle_obs"])
        n_episodes += int(ref["terminated"].sum() + ref["truncated"].sum())
    assert n_episodes >= 3 * batch  # the comparison crossed several auto-resets per env
    # the run met more than one way of ending
    outcomes = set(data["next", "robot", "info", "outcome"][data["next", "done"]].tolist())
    assert len(outcomes) >= 2


def test_batch_of_one_equals_the_wrapped_pettingzoo_env():
    """NavEnv(B=1, seed=s) is PettingZooWrapper(parallel_env) reset with seed s: the whole rollout."""
    n_steps, seed = 60, 5
    table = action_table(1, n_steps, seed=1)
    native = NavEnv("B", batch_size=[1], seed=seed, max_steps=15)
    wrapped = PettingZooWrapper(marl_nav.parallel_env("B", max_steps=15))
    ours = native.rollout(n_steps, make_policy(TableActor(table)), break_when_any_done=False)
    theirs = wrapped.rollout(
        n_steps,
        make_policy(TableActor(table)),
        break_when_any_done=False,
        auto_reset=False,
        tensordict=wrapped.reset(seed=seed),
    )
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True))
    for key in theirs.keys(True, True):
        assert ours[0][key].dtype == theirs[key].dtype, key
        torch.testing.assert_close(ours[0][key], theirs[key], rtol=0, atol=0, msg=key)
    assert theirs["next", "done"].sum() >= 3


def test_episode_seed_chains_over_many_episodes():
    """Env i's episodes are those of parallel_env reset with its seed, then reset() again and again."""
    n_steps, seed = 150, 3  # "left" from the start cell ends every episode at once: 150 episodes
    env = NavEnv("A", batch_size=[2], seed=seed)
    td = env.reset()
    played = [env.episode_seed.copy()]
    for _ in range(n_steps):
        td["robot", "action"] = torch.ones(2, 1, dtype=torch.int64)
        _, td = env.step_and_maybe_reset(td)
        played.append(env.episode_seed.copy())
    played = np.array(played)
    for i, env_seed in enumerate(env_seeds(seed, 2)):
        reference = marl_nav.parallel_env("A")
        reference.reset(seed=env_seed)
        expected = [reference.sim.seed]
        for _ in range(n_steps):
            reference.reset()
            expected.append(reference.sim.seed)
        assert played[:, i].tolist() == expected


@pytest.mark.parametrize(
    ("scenario", "batch", "overrides"),
    [
        ("A", 1, {}),
        ("A", 4, {}),
        ("train", 1, {}),
        ("train", 4, {}),
        ("B", 2, {}),
        ("C", 2, {}),
        ("D", 3, {"speed": 3}),
        ("C", 2, {"diagonals": True}),
        ("A", 2, {"actions": 5}),
        ("B", 1, {"actions": 8, "collision": "end"}),
        ("train", 2, {"actions": 9, "collision": "enter", "speed": 2}),
    ],
)
def test_check_env_specs(scenario, batch, overrides):
    check_env_specs(NavEnv(scenario, batch_size=[batch], seed=0, **overrides), seed=0)


def test_check_env_specs_multi_dim_batch():
    env = NavEnv("A", batch_size=[2, 3], seed=0)
    check_env_specs(env, seed=0)
    assert env.rollout(5, break_when_any_done=False)["next", "obstacle", "observation"].shape == (2, 3, 5, 3, 9)


@pytest.mark.parametrize("categorical", [True, False])
def test_specs_match_the_pettingzoo_wrapper(categorical):
    native = NavEnv("C", batch_size=[2], seed=0, speed=2, categorical_actions=categorical)
    wrapped = PettingZooWrapper(marl_nav.parallel_env("C", speed=2), categorical_actions=categorical)
    for name in ("full_observation_spec", "full_action_spec", "full_reward_spec", "full_done_spec"):
        ours, theirs = getattr(native, name), getattr(wrapped, name)
        assert set(ours.keys(True, True)) == set(theirs.keys(True, True)), name
        for key in theirs.keys(True, True):
            assert ours[key].shape == (2, *theirs[key].shape), (name, key)
            assert ours[key].dtype == theirs[key].dtype, (name, key)
            assert type(ours[key]).__name__ == type(theirs[key]).__name__, (name, key)


def test_partial_reset_only_touches_the_masked_envs():
    env = NavEnv("A", batch_size=[3], seed=2)
    td = env.reset()
    td = make_policy(TableActor(np.array([[0], [2], [0]])))(td)
    out = env.step(td)["next"]
    before = out.clone()
    seeds = env.episode_seed.copy()
    out["_reset"] = torch.tensor([[False], [True], [False]])
    reset = env.reset(out)
    assert torch.equal(reset[0]["robot", "observation"], before[0]["robot", "observation"])
    assert torch.equal(reset[2]["obstacle", "observation"], before[2]["obstacle", "observation"])
    assert reset[1]["robot", "info", "t"].item() == 0 and env.state.t.tolist() == [1, 0, 1]
    assert env.episode_seed[0] == seeds[0] and env.episode_seed[1] != seeds[1]


def test_stepping_a_finished_env_is_an_error():
    env = NavEnv("A", batch_size=[2], seed=0)
    td = env.reset()
    td["robot", "action"] = torch.tensor([[1], [1]])  # left from the start cell: off the grid
    td = env.step(td)
    assert td["next", "done"].all() and (td["next", "robot", "info", "outcome"] == Outcome.COLLISION_OFF_GRID).all()
    with pytest.raises(RuntimeError, match="reset them first"):
        env.step(td["next"].update(td.select(("robot", "action"))))


def test_seeding_is_reproducible_and_set_seed_chains():
    def run(env):
        return env.rollout(40, make_policy(TableActor(action_table(4, 40))), break_when_any_done=False)

    a, b = NavEnv("train", batch_size=[4], seed=7), NavEnv("train", batch_size=[4], seed=7)
    assert torch.equal(run(a)["next", "robot", "observation"], run(b)["next", "robot", "observation"])
    c = NavEnv("train", batch_size=[4], seed=8)
    assert not torch.equal(run(a)["obstacle", "observation"], run(c)["obstacle", "observation"])
    # set_seed returns the seed of a fifth env created alongside, as SerialEnv chains its workers
    assert a.set_seed(7) == env_seeds(7, 5)[4]
    assert a.env_seeds.tolist() == env_seeds(7, 4)
    # reset(seed=s) restarts every env's chain
    first = a.reset(seed=3)["robot", "observation"]
    assert torch.equal(first, NavEnv("train", batch_size=[4], seed=3).reset()["robot", "observation"])


def test_obstacles_fall_back_to_the_scenario_policy():
    """Without ("obstacle", "action") the env moves obstacles with its scenario's policy."""
    table = action_table(2, 30)
    with_module = NavEnv("D", batch_size=[2], seed=1).rollout(
        30, make_policy(TableActor(table)), break_when_any_done=False
    )
    without = NavEnv("D", batch_size=[2], seed=1).rollout(
        30, make_policy(TableActor(table), obstacle=None), break_when_any_done=False
    )
    assert ("obstacle", "action") not in without.keys(True)
    assert torch.equal(with_module["next", "obstacle", "observation"], without["next", "obstacle", "observation"])


class ChaseNet(torch.nn.Module):
    """Stands for a learned obstacle network: any module from observations to sub-moves."""

    def forward(self, x):
        return Chase().torch_forward(x)


def test_obstacle_module_by_name_or_path(tmp_path):
    obs = torch.rand(5, 3, 9) * 2 - 1
    td = TensorDict({("obstacle", "observation"): obs}, batch_size=[5])
    expected = torch.from_numpy(Chase()(obs.numpy()))
    assert torch.equal(obstacle_module("chase")(td.clone())["obstacle", "action"], expected)
    by_reference = obstacle_module(f"{__name__}:ChaseNet")  # any importable module, by reference
    assert torch.equal(by_reference(td.clone())["obstacle", "action"], expected)

    learned = ObstacleMLP(speed=1, hidden=(16,))
    path = tmp_path / "sub" / "mlp.pt"
    save_obstacle_policy(learned, path)
    loaded = obstacle_module(str(path))
    actions = loaded(td.clone())["obstacle", "action"]
    assert actions.shape == (5, 3, 1) and actions.dtype == torch.int64
    assert torch.equal(actions, learned(obs))
    assert [p.name for p in path.parent.iterdir()] == ["mlp.pt"]  # no temp file left behind

    # a learned policy is swapped in by configuration: the same call with a path instead of a name
    table = action_table(2, 20)
    data = NavEnv("A", batch_size=[2], seed=0).rollout(
        20, make_policy(TableActor(table), path), break_when_any_done=False
    )
    assert torch.equal(data["obstacle", "action"], learned(data["obstacle", "observation"]))


def test_obstacle_module_errors(tmp_path):
    with pytest.raises(ValueError, match="unknown obstacle policy 'walk'; allowed: chase, random_walk, stationary"):
        obstacle_module("walk")
    with pytest.raises(ValueError, match="'no_such_module:Net': cannot import it"):
        obstacle_module("no_such_module:Net")
    with pytest.raises(ValueError, match="'math:pi' is a float; allowed: an ObstaclePolicy"):
        obstacle_module("math:pi")
    with pytest.raises(FileNotFoundError, match="missing.pt: obstacle policy file not found"):
        obstacle_module(tmp_path / "missing.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="bad.pt: cannot load an obstacle policy"):
        load_module(bad)
    save_obstacle_policy(ObstacleMLP(speed=2), tmp_path / "good.pt")
    truncated = tmp_path / "truncated.pt"
    truncated.write_bytes((tmp_path / "good.pt").read_bytes()[:200])
    with pytest.raises(ValueError, match="truncated.pt: cannot load an obstacle policy"):
        load_module(truncated)
    weights = tmp_path / "weights.pt"
    torch.save({"w": torch.zeros(1)}, weights)
    with pytest.raises(ValueError, match="weights.pt: not an obstacle policy"):
        load_module(weights)
    payload = torch.load(tmp_path / "good.pt", weights_only=True)
    payload["hidden"] = [8]
    torch.save(payload, tmp_path / "mismatch.pt")
    with pytest.raises(ValueError, match="mismatch.pt: obstacle policy checkpoint does not match ObstacleMLP"):
        load_module(tmp_path / "mismatch.pt")
    with pytest.raises(ValueError, match=r"ObstacleMLP for speed 2 reads observations of 10 values \(8 \+ k\), got 9"):
        ObstacleMLP(speed=2)(torch.zeros(1, 3, 9))


def test_same_policy_runs_on_both_envs():
    """One TensorDictSequential (robot actor + scripted obstacles) drives NavEnv and the wrapper."""
    generator = torch.Generator().manual_seed(0)

    def act(obs):
        return torch.randint(0, 4, obs.shape[:-1], generator=generator)

    robot = TensorDictModule(act, in_keys=[("robot", "observation")], out_keys=[("robot", "action")])
    policy = make_policy(robot, RandomWalk())
    native = NavEnv("A", batch_size=[4], seed=0).rollout(25, policy, break_when_any_done=False)
    wrapped = PettingZooWrapper(marl_nav.parallel_env("A")).rollout(25, policy, break_when_any_done=False)
    assert native["robot", "action"].shape == (4, 25, 1) and wrapped["robot", "action"].shape == (25, 1)
    assert native["obstacle", "action"].shape == (4, 25, 3, 1) and wrapped["obstacle", "action"].shape == (25, 3, 1)


def test_bad_arguments_give_clear_errors():
    with pytest.raises(ValueError, match="batch_size must be a non-empty shape"):
        NavEnv("A", batch_size=[])
    with pytest.raises(marl_nav.ScenarioError, match="no such scenario"):
        NavEnv("nowhere")
    with pytest.raises(ValueError, match=r"seed must be an integer in \[0, 2\*\*63\) or None, got -1"):
        NavEnv("A", seed=-1)
    with pytest.raises(ValueError, match="seed must be an integer"):
        NavEnv("A").set_seed(1.5)
    with pytest.raises(TypeError, match="unexpected arguments"):
        NavEnv("A").reset(options={})
    env = NavEnv("A", batch_size=[2], seed=0)
    td = env.reset()
    with pytest.raises(KeyError, match="no \\('robot', 'action'\\)"):
        env.step(td.clone())
    with pytest.raises(
        ValueError, match=r"robot actions must be in 0..3 \(0 right, 1 left, 2 up, 3 down\), got \[0, 4\]"
    ):
        env.step(td.clone().set(("robot", "action"), torch.tensor([[0], [4]])))
    bad = td.clone().set(("robot", "action"), torch.zeros(2, 1, dtype=torch.int64))
    bad["obstacle", "action"] = torch.full((2, 3, 1), 5)
    with pytest.raises(ValueError, match=r"obstacle sub-moves must be in 0..4 .*, got values \[5\]"):
        env.step(bad)


DOCS = Path(__file__).resolve().parents[2] / "docs" / "torchrl.md"


@pytest.mark.parametrize("index", range(4))
def test_docs_examples_run(index, capsys):
    """Every Python example of docs/torchrl.md runs as written."""
    blocks = re.findall(r"```python\n(.*?)```", DOCS.read_text(encoding="utf-8"), re.S)
    assert len(blocks) == 4
    with warnings.catch_warnings():
        # importing torchrl.collectors (0.14) defines its own deprecated weight updaters
        warnings.filterwarnings("ignore", "Creating .* which inherits from WeightUpdaterBase", DeprecationWarning)
        exec(compile(blocks[index], f"{DOCS}:example {index + 1}", "exec"), {})
    assert "torch.Size" in capsys.readouterr().out


def test_batch_equals_serial_envs_of_one():
    """NavEnv(B) seeded s equals TorchRL's SerialEnv of B NavEnv(B=1) seeded s (its seed chain)."""
    table = action_table(3, 40)
    serial = SerialEnv(3, lambda: NavEnv("C", batch_size=[1], max_steps=15))
    serial.set_seed(4)
    theirs = serial.rollout(40, make_policy(TableActor(table)), break_when_any_done=False)
    serial.close()
    ours = NavEnv("C", batch_size=[3], seed=4, max_steps=15).rollout(
        40, make_policy(TableActor(table)), break_when_any_done=False
    )
    for key in [
        ("robot", "observation"),
        ("next", "obstacle", "observation"),
        ("next", "robot", "reward"),
        ("next", "done"),
    ]:
        assert torch.equal(ours[key], theirs[key][:, 0]), key
    assert ours["next", "done"].sum() >= 6


def test_one_hot_actions_play_the_same_episodes():
    table = action_table(2, 40)

    def one_hot_robot(obs, calls=[0]):  # noqa: B006 - the call counter
        action = torch.as_tensor(table)[:, calls[0]].reshape(obs.shape[:-1])
        calls[0] += 1
        return torch.nn.functional.one_hot(action, 4)

    robot = TensorDictModule(one_hot_robot, in_keys=[("robot", "observation")], out_keys=[("robot", "action")])
    one_hot = NavEnv("B", batch_size=[2], seed=9, categorical_actions=False)
    check_env_specs(one_hot, seed=0)
    policy = make_policy(robot, RandomWalk().as_module("obstacle", one_hot=True))
    ours = NavEnv("B", batch_size=[2], seed=9, categorical_actions=False).rollout(40, policy, break_when_any_done=False)
    plain = NavEnv("B", batch_size=[2], seed=9).rollout(40, make_policy(TableActor(table)), break_when_any_done=False)
    assert ours["robot", "action"].shape == (2, 40, 1, 4) and ours["obstacle", "action"].shape[-1] == 5
    assert torch.equal(ours["next", "robot", "observation"], plain["next", "robot", "observation"])
    assert torch.equal(ours["next", "obstacle", "observation"], plain["next", "obstacle", "observation"])


def test_direct_writes_gives_the_same_outputs():
    """direct_writes changes only how outputs are stored: a Q-actor with exploration acts the same."""
    env = NavEnv("A", batch_size=[3], seed=0)

    def actor():
        torch.manual_seed(0)
        return TensorDictSequential(
            QValueActor(
                MLP(in_features=8, out_features=4, num_cells=[16]),
                in_keys=[("robot", "observation")],
                action_space="categorical",
                action_key=("robot", "action"),
                action_value_key=("robot", "action_value"),
                chosen_action_value_key=("robot", "chosen_action_value"),
            ),
            EGreedyModule(env.full_action_spec["robot", "action"], eps_init=0.5, action_key=("robot", "action")),
        )

    td = env.reset()
    plain, fast = make_policy(actor()), direct_writes(make_policy(actor()))
    for _ in range(5):
        torch.manual_seed(1)
        expected = plain(td.clone())
        torch.manual_seed(1)
        got = fast(td.clone())
        assert (expected == got).all()
        td = env.step_and_maybe_reset(expected)[1]
    assert all(getattr(m, "_direct_writes", False) for m in fast.modules() if isinstance(m, TensorDictModule))


def test_a_scenario_without_dynamic_obstacles_has_no_obstacle_group():
    scenario = parse_scenario('name = "open"\nmap = """\n...G\n....\nS...\n"""\n')
    env = NavEnv(scenario, batch_size=[2], seed=0)
    check_env_specs(env, seed=0)
    wrapped = PettingZooWrapper(marl_nav.parallel_env(scenario))
    for name in ("full_observation_spec", "full_action_spec", "full_done_spec"):
        keys = set(getattr(env, name).keys(True, True))
        assert keys == set(getattr(wrapped, name).keys(True, True)) and not any(k[0] == "obstacle" for k in keys)
    data = env.rollout(30, make_policy(TableActor(action_table(2, 30)), obstacle=None), break_when_any_done=False)
    assert data["next", "done"].any()


@pytest.mark.parametrize("n_envs", [1, 3])
def test_replay_writes_equal_their_plain_definition(n_envs):
    """robot_transitions and store (the training loop's fast paths) write what select + squeeze +
    extend would: the same rows, keys, shapes and dtypes, at the same cursor."""
    from marl_nav.rl.config import preset

    with warnings.catch_warnings():  # importing torchrl.collectors warns about its own weight updaters
        warnings.simplefilter("ignore", DeprecationWarning)
        from marl_nav.rl import factories as F

    cfg = preset("paper", scenario="B", num_envs=n_envs, loop="collector")
    env = F.make_env(cfg, seed=0)
    policy = F.make_policy(F.make_model(cfg, env), F.make_exploration(cfg, env), F.make_obstacle_module(env.scenario))
    collector = F.make_collector(env, policy, cfg)
    plain, fast = F.make_replay_buffer(cfg), F.make_replay_buffer(cfg)
    for _, data in zip(range(40), collector, strict=False):
        expected = data.select(*F.TRANSITION_KEYS)
        expected[F.ROBOT] = expected[F.ROBOT].squeeze(-1)
        expected["next", F.ROBOT] = expected["next", F.ROBOT].squeeze(-1)
        got = F.robot_transitions(data)
        assert got.batch_size == expected.batch_size == (n_envs, 1)
        assert set(got.keys(True, True)) == set(expected.keys(True, True))
        for key in expected.keys(True, True):
            assert got[key].shape == expected[key].shape and got[key].dtype == expected[key].dtype, key
        assert (got == expected).all()
        plain.extend(expected.reshape(-1))
        F.store(fast, got)
    collector.shutdown()
    assert len(plain) == len(fast) == 40 * n_envs
    assert plain.writer.state_dict() == fast.writer.state_dict()
    assert (plain[:] == fast[:]).all()
