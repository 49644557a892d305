"""The documentation runs: every script in docs/examples/ and every python block of docs/usage.md."""

import importlib.util
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from marl_nav.core import Outcome

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ROOT / "docs" / "examples"
OUTCOMES = {o.name.lower() for o in Outcome if o != Outcome.RUNNING}
# a version or deprecation complaint from PettingZoo/TorchRL/Gymnasium fails the example
WARNINGS_AS_ERRORS = ["-W", "error::UserWarning", "-W", "error::FutureWarning"]
TIMEOUT = 600  # a cold torch import and compile on a loaded 2-core machine; a hang still fails


def run(args: list[str]) -> str:
    result = subprocess.run(
        [sys.executable, *WARNINGS_AS_ERRORS, *args], capture_output=True, text=True, cwd=ROOT, timeout=TIMEOUT
    )
    assert result.returncode == 0, f"{args} failed:\n{result.stdout}\n{result.stderr}"
    return result.stdout


def outcome_counts(stdout: str) -> Counter:
    counts = Counter({m[1]: int(m[2]) for m in re.finditer(r"^  (\w+): (\d+)$", stdout, re.M)})
    assert counts and set(counts) <= OUTCOMES, stdout
    return counts


def check_pettingzoo_episode(stdout: str) -> None:
    match = re.search(r"^outcome (\w+) after (\d+) steps, robot return (-?[\d.]+)$", stdout, re.M)
    assert match and match[1] in OUTCOMES and 1 <= int(match[2]) <= 200, stdout
    frames = [block for block in stdout.split("\n\n") if "t=" in block]
    assert stdout.count("t=0") == 1 and f"t={match[2]}" in stdout, stdout  # first and last frame drawn
    assert frames and "agents: robot, obstacle_0, obstacle_1, obstacle_2" in stdout


def check_torchrl_collector(stdout: str) -> None:
    assert re.search(r"^frames collected: 500$", stdout, re.M), stdout
    ended = int(re.search(r"^episodes ended: (\d+)$", stdout, re.M)[1])
    assert ended >= 1 and sum(outcome_counts(stdout).values()) == ended
    assert "'obstacle': ['obstacle_0', 'obstacle_1', 'obstacle_2', 'obstacle_3']" in stdout  # scenario B


def check_gymnasium_view(stdout: str) -> None:
    match = re.search(r"^(\d+) random episodes on scenario B with 4 vector envs$", stdout, re.M)
    assert match and int(match[1]) >= 12, stdout
    assert sum(outcome_counts(stdout).values()) == int(match[1])
    assert re.search(r"^return mean -?[\d.]+, length mean [\d.]+$", stdout, re.M)


def check_sb3_dqn(stdout: str) -> None:
    assert "DQN after 300 steps on scenario A, 2 greedy episodes:" in stdout
    assert sum(outcome_counts(stdout).values()) == 2


# script -> (arguments, check of its output, module it needs)
CASES = {
    "pettingzoo_episode.py": (["--scenario", "A", "--seed", "0"], check_pettingzoo_episode, None),
    "torchrl_collector.py": (["--scenario", "B", "--frames", "500"], check_torchrl_collector, None),
    "gymnasium_view.py": (["--episodes", "12"], check_gymnasium_view, None),
    "sb3_dqn.py": (["--steps", "300", "--episodes", "2"], check_sb3_dqn, "stable_baselines3"),
}


def test_every_example_is_run():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(CASES)


@pytest.mark.parametrize("script", sorted(CASES))
def test_example(script):
    args, check, needs = CASES[script]
    if needs:
        pytest.importorskip(needs)
    check(run([str(EXAMPLES / script), *args]))


def test_collector_example_q_network_policy():
    """The example's MLP -> QValueModule -> EGreedyModule actor acts on the nested robot keys."""
    from torchrl.envs import PettingZooWrapper

    import marl_nav

    spec = importlib.util.spec_from_file_location("torchrl_collector", EXAMPLES / "torchrl_collector.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    env = PettingZooWrapper(marl_nav.parallel_env("A", speed=2))
    policy = example.make_policy(env, "qnet", lidar_range=3)
    rollout = env.rollout(20, policy=policy, auto_reset=False, tensordict=env.reset(seed=0))
    assert env.full_action_spec["robot", "action"].is_in(rollout["robot", "action"][0])
    assert env.full_action_spec["obstacle", "action"].is_in(rollout["obstacle", "action"][0])
    assert rollout["robot", "action_value"].shape[-2:] == (1, 4)


def test_usage_snippets_run():
    """The python blocks of docs/usage.md, in order, in one interpreter (one torch import)."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "usage.md").read_text(), re.S)
    assert len(blocks) >= 6
    if importlib.util.find_spec("stable_baselines3") is None:  # the optional `bench` extra
        blocks = [b for b in blocks if "stable_baselines3" not in b]
    # each block in its own namespace, as a reader pasting it would run it
    program = "\n".join(f"exec({block!r}, {{'__name__': '__main__'}})" for block in blocks)
    stdout = run(["-c", program])
    assert "COLLISION" in stdout or "SUCCESS" in stdout or "TIMEOUT" in stdout
    assert "episodes ended" in stdout
