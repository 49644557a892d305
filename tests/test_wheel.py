"""The wheel as a new user installs it: one top-level package, and it works outside the checkout.

Builds the wheel from a copy of the project's files, installs it (without dependencies) into a
fresh virtual environment outside the checkout, whose dependencies come from this test's own
environment (a path entry, not a site dir: the editable install of marl_nav found there is not
activated), then runs the package from another folder.
"""

import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ["pyproject.toml", "README.md", "LICENSE", "marl_nav", "policies", "scenarios"]


def _run(args, **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(args, capture_output=True, text=True, timeout=600, **kwargs)
    assert done.returncode == 0, f"{' '.join(map(str, args))} failed:\n{done.stdout}\n{done.stderr}"
    return done


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    src = tmp_path_factory.mktemp("src")
    for name in SOURCES:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(path, src / name)
    out = tmp_path_factory.mktemp("dist")
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out), str(src)])
    (found,) = out.glob("marl_nav-*.whl")
    return found


@pytest.fixture(scope="module")
def venv(tmp_path_factory, wheel) -> Path:
    root = tmp_path_factory.mktemp("venv")
    _run([sys.executable, "-m", "venv", str(root)])
    python = root / "bin" / "python"
    purelib = _run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    # the dependencies (torch, torchrl, ...) from this environment: its site directories as plain path
    # entries after the venv's own (every one of them: an environment may itself chain to another's)
    sites = [p for p in sys.path if p.rstrip("/").endswith("site-packages")] or [sysconfig.get_paths()["purelib"]]
    Path(purelib, "_deps.pth").write_text("".join(f"{p}\n" for p in sites))
    _run([python, "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)])
    return root


def test_the_wheel_installs_only_marl_nav(wheel):
    names = zipfile.ZipFile(wheel).namelist()
    top = {name.split("/")[0] for name in names}
    dist_info = "-".join(wheel.name.split("-")[:2]) + ".dist-info"
    assert top == {"marl_nav", dist_info}, f"the wheel installs {sorted(top - {dist_info})}"
    for data in (
        "marl_nav/scenarios/A.toml",
        "marl_nav/scenarios/unseen/pocket.toml",
        "marl_nav/scenarios/unseen/generated.toml",
        "marl_nav/policies/checkpoints/paper-s0/best_model.pt",
    ):
        assert data in names


def test_the_installed_package_works_from_another_folder(venv, tmp_path):
    python, cli = venv / "bin" / "python", venv / "bin" / "marl-nav"
    where = _run(
        [python, "-c", "import marl_nav, marl_nav.policies, marl_nav.scenarios as s; print(marl_nav.__file__)"],
        cwd=tmp_path,
    ).stdout
    assert where.startswith(str(venv)), f"marl_nav was imported from {where}, not from the fresh venv"
    listed = _run([cli, "scenarios", "list"], cwd=tmp_path).stdout
    assert all(name in listed for name in ("A", "B", "C", "D", "train", "unseen/pocket", "unseen/generated"))
    episode = _run([cli, "simulate", "--scenario", "A", "--policy", "astar", "--episodes", "1"], cwd=tmp_path)
    assert "summary: 1 episodes" in episode.stdout
    load = "from marl_nav.policies.dqn import DQNPlanner; p = DQNPlanner(); print(p.checkpoint, p.obs_dim)"
    loaded = _run([python, "-c", load], cwd=tmp_path).stdout
    assert loaded.startswith(str(venv)) and loaded.strip().endswith(" 8")
    _run([python, "-c", "import importlib.util as u; assert u.find_spec('policies') is None"], cwd=tmp_path)
