"""A learned obstacle policy plugs in by path: scenario files, every command, mixtures, the oracle's refusal."""

import re
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import marl_nav
from marl_nav import core
from marl_nav.cli import main
from marl_nav.evaluation import run_planner_episodes
from marl_nav.models import ObstacleMLP, save_obstacle_policy
from marl_nav.policies import LearnedObstacles, Mixture, RandomWalk, obstacle_policy
from marl_nav.policies.oracle import solve_all
from marl_nav.policies.registry import make_planner
from marl_nav.scenario import ScenarioError, load_scenario


def saved(path, speed=1, seed=0, **kwargs):
    torch.manual_seed(seed)
    save_obstacle_policy(ObstacleMLP(speed, (16,), **kwargs), path)
    return str(path)


@pytest.fixture(scope="module")
def policy(tmp_path_factory):
    return saved(tmp_path_factory.mktemp("policy") / "walkers.pt")


@torch.no_grad()
def test_a_learned_policy_samples_its_moves_with_the_episode_noise(policy):
    net = LearnedObstacles(policy).net
    obs = torch.rand(6, 4, 9)
    probs = net.logits(obs).softmax(-1)[..., 0, :]  # (6, 4, 5)
    moves = LearnedObstacles(policy)(obs.numpy())
    cdf = probs.cumsum(-1).numpy()
    u = obs[..., 8].numpy()
    expected = (u[..., None] >= cdf).sum(-1)  # inverse CDF of each obstacle's distribution
    np.testing.assert_array_equal(moves[..., 0], np.minimum(expected, 4))
    # frequencies follow the distribution as the noise sweeps [0, 1)
    grid = obs[:1, :1].repeat(4000, 1, 1)
    grid[..., 8] = (torch.arange(4000) + 0.5).reshape(-1, 1) / 4000
    counts = np.bincount(LearnedObstacles(policy)(grid.numpy()).ravel(), minlength=5) / 4000
    np.testing.assert_allclose(counts, net.logits(grid[:1]).softmax(-1)[0, 0, 0].numpy(), atol=1e-3)


def test_scenario_file_names_the_policy_relative_to_itself(policy, tmp_path):
    folder = tmp_path / "maps"
    folder.mkdir()
    saved(folder / "mine.pt")
    text = load_scenario("B").source
    toml = Path(text).read_text().replace('policy = "random_walk"', 'policy = "mine.pt"')
    (folder / "B-learned.toml").write_text(toml)
    scenario = load_scenario(folder / "B-learned.toml")
    assert scenario.obstacle_policy == str(folder / "mine.pt")
    env = marl_nav.parallel_env(scenario)
    episode = marl_nav.run_episode(env, make_planner("astar"), seed=0)
    assert episode.steps > 0
    (folder / "B-missing.toml").write_text(toml.replace("mine.pt", "other.pt"))
    with pytest.raises(
        ScenarioError, match=r"B-missing.toml: field 'obstacles.policy': other.pt: obstacle policy file not found"
    ):
        load_scenario(folder / "B-missing.toml")


def test_loader_errors_are_one_line(policy, tmp_path):
    with pytest.raises(ScenarioError, match="trained for speed 1; the scenario runs speed 3"):
        load_scenario("B", obstacle_policy=policy, speed=3)
    five = saved(tmp_path / "five.pt", n_agents=5)
    with pytest.raises(ScenarioError, match="independent parameters for 5 obstacles; the scenario has 4"):
        load_scenario("B", obstacle_policy=five)
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with pytest.raises(ScenarioError, match="junk.pt: cannot load an obstacle policy"):
        load_scenario("B", obstacle_policy=str(tmp_path / "junk.pt"))
    with pytest.raises(ValueError, match="unknown obstacle policy 'zigzag'; allowed: chase, random_walk"):
        obstacle_policy("zigzag")


def test_a_waypoint_policy_reads_the_state(tmp_path):
    path = saved(tmp_path / "yield.pt", extra_obs=2, objective="yield")
    scenario = load_scenario("B", obstacle_policy=path)
    state = scenario.initial_state([4])
    params = scenario.params()
    _, obs = core.observe(params, state)
    learned = obstacle_policy(path)
    with_waypoint = np.concatenate([obs, core.waypoint_offsets(state)], -1)
    np.testing.assert_array_equal(learned(obs, state), learned.net(torch.from_numpy(with_waypoint)).numpy())
    with pytest.raises(ValueError, match="also reads its objective's observation .'yield'.*policy.obs, state."):
        learned(obs)


def test_a_mixture_draws_one_member_per_episode(policy):
    mix = obstacle_policy(f"mix:random_walk,{policy}")
    assert isinstance(mix, Mixture) and mix.robot_dependent
    scenario = load_scenario("B", obstacle_policy=f"mix:random_walk,{policy}")
    state = scenario.initial_state(np.arange(200))
    _, obs = core.observe(scenario.params(), state)
    choice = mix.choice(state)
    assert 0.35 < choice.mean() < 0.65  # both members, about half each
    moves = mix(obs, state)
    np.testing.assert_array_equal(moves[choice == 0], RandomWalk()(obs[choice == 0]))
    np.testing.assert_array_equal(moves[choice == 1], LearnedObstacles(policy)(obs[choice == 1]))
    np.testing.assert_array_equal(mix.choice(scenario.initial_state(np.arange(200))), choice)  # a seed fixes it


def test_the_oracle_and_hindsight_refuse_robot_dependent_walkers_with_their_message(policy):
    message = "depends on the robot, so the walkers' future is no function of the seed and their cells; allowed: random_walk, stationary"
    for walkers in (policy, "chase", f"mix:random_walk,{policy}"):
        scenario = load_scenario("B", obstacle_policy=walkers)
        with pytest.raises(ValueError, match=f"oracle: obstacle policy '{re.escape(walkers)}' {message}"):
            solve_all(scenario, [0])
        for planner in ("oracle", "hindsight"):
            with pytest.raises(ValueError, match=f"{planner}: obstacle policy .* {message}"):
                run_planner_episodes(scenario, make_planner(planner), [0])


def test_every_command_takes_obstacle_policy(policy, tmp_path, capsys):
    common = ["--obstacle-policy", policy]
    assert main(["simulate", "--scenario", "B", "--policy", "astar", "--episodes", "2", *common]) == 0
    assert f"{policy}, speed 1" in capsys.readouterr().out
    for command in (
        ["compare", "--scenarios", "B", "--planners", "astar,dqn", "--episodes", "3", "--quiet"],
        ["stress", "--scenario", "B", "--speeds", "1", "--planners", "astar", "--episodes", "3", "--quiet"],
        ["render", "--only", "trajectories,gif", "--scenarios", "B", "--scenario", "B", "--planners", "astar,dqn"],
        ["reproduce", "--scenarios", "B", "--speeds", "1", "--planners", "astar", "--episodes", "2", "--quiet"],
    ):
        out = tmp_path / command[0]
        assert main([*command, *common, "--out", str(out)]) == 0, capsys.readouterr().err
        assert any(out.iterdir())
    assert policy in (tmp_path / "compare" / "table1.json").read_text()  # recorded with the results
    assert main(["compare", "--scenarios", "B", "--planners", "oracle", "--episodes", "2", *common]) == 2
    assert "oracle: obstacle policy" in capsys.readouterr().err
    assert main(["stress", "--scenario", "B", "--speeds", "1-2", "--planners", "astar", *common]) == 2
    assert "trained for speed 1; the scenario runs speed 2" in capsys.readouterr().err


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31), speed=st.integers(1, 3), net_seed=st.integers(0, 1000))
def test_a_learned_policy_never_puts_a_walker_on_a_wall_the_goal_or_another(tmp_path_factory, seed, speed, net_seed):
    path = saved(tmp_path_factory.mktemp("p") / "p.pt", speed=speed, seed=net_seed)
    scenario = load_scenario("train", obstacle_policy=path, speed=speed, max_steps=40)
    episodes = run_planner_episodes(scenario, make_planner("random"), [seed], record=True)
    state = scenario.initial_state([seed])
    walls, goal = state.walls[0], tuple(state.goal[0])
    for cells in episodes.tracks[0]:  # (K, 2) after every sub-move
        assert not walls[cells[:, 0], cells[:, 1]].any()
        assert goal not in {tuple(c) for c in cells}
        assert len({tuple(c) for c in cells}) == len(cells)
