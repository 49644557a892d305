"""The command line starts without torch: `marl-nav --help` and `marl-nav scenarios list` import
neither torch nor TorchRL (seconds of start-up); a sub-command that trains imports them itself."""

import subprocess
import sys

import pytest

HEAVY = ("torch", "torchrl", "tensordict")

CHECK = """
import sys
{code}
heavy = [m for m in {heavy!r} if m in sys.modules]
assert not heavy, f"imported {{heavy}}"
"""


def run_python(code: str) -> subprocess.CompletedProcess:
    source = CHECK.format(code=code, heavy=HEAVY)
    return subprocess.run([sys.executable, "-c", source], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "code",
    [
        "import marl_nav.cli",
        "import marl_nav.cli; marl_nav.cli.build_parser()",  # every sub-command's parser: marl-nav --help
        "from marl_nav import cli; assert cli.main(['scenarios', 'list']) == 0",
        "import marl_nav.rl.config, marl_nav.rl.obstacle_config",
    ],
    ids=["import", "help", "scenarios-list", "configs"],
)
def test_the_command_line_does_not_import_torch(code):
    run = run_python(code)
    assert run.returncode == 0, run.stderr


def test_the_rl_package_still_gives_its_names():
    from marl_nav import rl
    from marl_nav.rl.env import NavEnv

    assert rl.NavEnv is NavEnv and "NavEnv" in dir(rl)
    with pytest.raises(AttributeError, match="no attribute 'Nope'"):
        rl.Nope  # noqa: B018
