"""Property tests: random small worlds and random action sequences keep every invariant of the rules."""

import numpy as np
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from marl_nav import core
from marl_nav.core import COLLISIONS, Outcome
from marl_nav.policies import RandomWalk
from marl_nav.scenario import ScenarioError, parse_scenario

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def worlds(draw):
    """(Params, State) of one random small world: walls, goal, robot and obstacles on distinct free cells."""
    width, height = draw(st.integers(2, 7)), draw(st.integers(2, 7))
    cells = width * height
    walls = np.array(draw(st.lists(st.sampled_from([False, False, True]), min_size=cells, max_size=cells)))
    walls = walls.reshape(width, height)
    free = [tuple(c) for c in np.argwhere(~walls)]
    assume(len(free) >= 2)
    n_obstacles = draw(st.integers(0, min(4, len(free) - 2)))
    picked = draw(st.permutations(free))[: n_obstacles + 2]
    goal, robot, obstacles = picked[0], picked[1], picked[2:]
    params = core.Params(
        width=width,
        height=height,
        n_obstacles=n_obstacles,
        speed=draw(st.integers(1, 4)),
        max_steps=draw(st.integers(1, 12)),
        lidar_range=draw(st.integers(1, 4)),
        rewards=core.Rewards(*draw(st.lists(st.integers(-8, 8), min_size=5, max_size=5, unique=True))),
    )
    key = core.seed_to_key(draw(st.integers(0, 2**31)))
    state = core.make_state(params, walls[None], [goal], [robot], np.array(obstacles).reshape(1, -1, 2), key)
    return params, state


def check_positions(params, state):
    walls = state.walls[0]
    x, y = state.robot[0]
    assert 0 <= x < params.width and 0 <= y < params.height
    assert not walls[x, y]
    cells = state.obstacles[0]
    assert core.in_grid(params, cells).all()
    assert not walls[cells[:, 0], cells[:, 1]].any()
    assert len({tuple(c) for c in cells}) == len(cells)  # no two obstacles share a cell


def check_observation(params, state):
    robot_obs, obstacle_obs = core.observe(params, state)
    for lidar in (robot_obs[0, 4:], obstacle_obs[0, :, 2:6].ravel()):
        assert ((lidar > 0) & (lidar <= 1)).all()
        # a reading is d / R for a whole number of cells d in 1..R
        d = lidar * params.lidar_range
        assert np.allclose(d, np.round(d), atol=1e-5)
    assert ((robot_obs[0, :4] >= 0) & (robot_obs[0, :4] < 1)).all()
    assert ((obstacle_obs[..., :2] >= 0) & (obstacle_obs[..., :2] < 1)).all()
    assert (np.abs(obstacle_obs[..., 6:8]) < 1).all()
    assert ((obstacle_obs[..., 8:] >= 0) & (obstacle_obs[..., 8:] < 1)).all()
    return obstacle_obs


def run_checked_episode(params, state, actions, moves):
    """Step with the given robot actions and sub-moves, checking every rule's invariant."""
    table = params.rewards
    check_positions(params, state)
    for t, action in enumerate(actions):
        before_robot, before_obstacles = state.robot[0].copy(), state.obstacles[0].copy()
        result = core.step(params, state, np.array([action]), moves[t][None])
        outcome, reward = Outcome(int(result.outcome[0])), float(result.reward[0])
        check_positions(params, state)
        check_observation(params, state)
        assert state.t[0] == t + 1
        # outcome, flags and reward agree
        assert result.terminated[0] == (outcome == Outcome.SUCCESS or outcome in COLLISIONS)
        assert result.truncated[0] == (outcome == Outcome.TIMEOUT)
        assert not (result.terminated[0] and result.truncated[0])
        if outcome == Outcome.TIMEOUT:
            assert state.t[0] == params.max_steps
        expected = {
            Outcome.SUCCESS: {table.goal},
            Outcome.RUNNING: {table.closer, table.farther},
            Outcome.TIMEOUT: {table.closer, table.farther},
        }.get(outcome, {table.collision})
        assert reward in expected
        # the robot moves by its action unless it hit the border or a wall
        target = before_robot + core.ROBOT_DELTAS[action]
        if outcome in (Outcome.COLLISION_OFF_GRID, Outcome.COLLISION_STATIC):
            assert (state.robot[0] == before_robot).all()
        else:
            assert (state.robot[0] == target).all()
        assert (outcome == Outcome.SUCCESS) == (state.robot[0] == state.goal[0]).all()
        # obstacles: frozen on success, else at most one cell per sub-move, never onto the goal
        trajectory = result.trajectory[0]
        assert (trajectory[0] == before_obstacles).all() and (trajectory[-1] == state.obstacles[0]).all()
        assert (np.abs(np.diff(trajectory, axis=0)).sum(-1) <= 1).all()
        assert not (trajectory == state.goal[0]).all(-1).any()
        if outcome == Outcome.SUCCESS:
            assert (trajectory == before_obstacles).all()
        hit = (trajectory == state.robot[0]).all(-1).any()
        if outcome in (Outcome.RUNNING, Outcome.TIMEOUT, Outcome.COLLISION_DYNAMIC):
            assert hit == (outcome == Outcome.COLLISION_DYNAMIC)
        if outcome != Outcome.RUNNING:
            event(outcome.name)
            return outcome
    return Outcome.RUNNING


@SETTINGS
@given(worlds(), st.data())
def test_random_worlds_and_actions_keep_the_invariants(world, data):
    params, state = world
    n = params.max_steps
    actions = data.draw(st.lists(st.integers(0, 3), min_size=n, max_size=n))
    moves = np.array(
        data.draw(st.lists(st.integers(0, 4), min_size=n * params.n_obstacles * params.speed,
                           max_size=n * params.n_obstacles * params.speed))
    ).reshape(n, params.n_obstacles, params.speed)  # fmt: skip
    outcome = run_checked_episode(params, state, actions, moves)
    assert outcome != Outcome.RUNNING  # max_steps actions always end the episode


@st.composite
def scenario_texts(draw):
    """A scenario file drawn at random: map with S, G and o, speed, horizon, range, rewards."""
    width, height = draw(st.integers(3, 8)), draw(st.integers(3, 8))
    symbols = draw(st.lists(st.sampled_from(".....#o"), min_size=width * height, max_size=width * height))
    cells = draw(st.permutations(range(width * height)))
    symbols[cells[0]], symbols[cells[1]] = "S", "G"
    rows = ["".join(symbols[r * width : (r + 1) * width]) for r in range(height)]
    speed, max_steps, lidar_range = draw(st.integers(1, 4)), draw(st.integers(1, 30)), draw(st.integers(1, 3))
    goal, collision, closer, farther = draw(st.lists(st.integers(-9, 9), min_size=4, max_size=4, unique=True))
    return (
        f'name = "random"\nmax_steps = {max_steps}\nlidar_range = {lidar_range}\n'
        f'map = """\n' + "\n".join(rows) + '\n"""\n'
        f"[obstacles]\nspeed = {speed}\n"
        f"[rewards]\ngoal = {goal}\ncollision = {collision}\ncloser = {closer}\nfarther = {farther}\n"
    )


@SETTINGS
@given(scenario_texts(), st.integers(0, 2**31), st.data())
def test_random_scenarios_under_the_random_walk(text, seed, data):
    try:
        scenario = parse_scenario(text)
    except ScenarioError:
        assume(False)  # the goal happened to be walled off
    params = scenario.params()
    state = scenario.initial_state([seed])
    assert (state.robot[0] == scenario.start).all() and (state.goal[0] == scenario.goal).all()
    policy = RandomWalk()
    n = params.max_steps
    actions = data.draw(st.lists(st.integers(0, 3), min_size=n, max_size=n))
    moves = []
    probe = state.copy()
    for action in actions:  # the walk's sub-moves depend on the obstacles' observations
        _, obs = core.observe(params, probe)
        moves.append(policy(obs)[0])
        if core.step(params, probe, np.array([action]), moves[-1][None]).outcome[0] != Outcome.RUNNING:
            break
    moves += [moves[-1]] * (n - len(moves))
    outcome = run_checked_episode(params, state, actions, np.array(moves))
    assert outcome != Outcome.RUNNING
    assert (state.robot == probe.robot).all() and (state.obstacles == probe.obstacles).all()


@st.composite
def batches(draw):
    """(Params, State) of 2-5 random worlds of one shape (walls, cells and keys differ)."""
    params, first = draw(worlds())
    states = [first]
    for _ in range(draw(st.integers(1, 4))):
        cells = params.width * params.height
        walls = np.array(draw(st.lists(st.sampled_from([False, False, True]), min_size=cells, max_size=cells)))
        walls = walls.reshape(params.width, params.height)
        free = [tuple(c) for c in np.argwhere(~walls)]
        assume(len(free) >= params.n_obstacles + 2)
        picked = draw(st.permutations(free))[: params.n_obstacles + 2]
        key = core.seed_to_key(draw(st.integers(0, 2**31)))
        obstacles = np.array(picked[2:]).reshape(1, -1, 2)
        states.append(core.make_state(params, walls[None], [picked[0]], [picked[1]], obstacles, key))
    return params, core.concat_states(states)


@SETTINGS
@given(batches(), st.data())
def test_a_random_batch_steps_like_its_environments_alone(batch, data):
    params, state = batch
    alone = [state.index(i) for i in range(state.batch_size)]
    for _ in range(params.max_steps):
        b = state.batch_size
        action = np.array(data.draw(st.lists(st.integers(0, 3), min_size=b, max_size=b)))
        n = b * params.n_obstacles * params.speed
        moves = np.array(data.draw(st.lists(st.integers(0, 4), min_size=n, max_size=n))).reshape(
            b, params.n_obstacles, params.speed
        )
        result = core.step(params, state, action, moves)
        robot_obs, obstacle_obs = core.observe(params, state)
        for i, one in enumerate(alone):
            single = core.step(params, one, action[i : i + 1], moves[i : i + 1])
            for name in ("reward", "outcome", "trajectory"):
                assert (getattr(single, name)[0] == getattr(result, name)[i]).all()
            r, o = core.observe(params, one)
            assert (r[0] == robot_obs[i]).all() and (o[0] == obstacle_obs[i]).all()
        running = result.outcome == Outcome.RUNNING  # finished envs leave the batch
        if not running.any():
            break
        state = state.index(running)
        alone = [one for one, keep in zip(alone, running, strict=True) if keep]
