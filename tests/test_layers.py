"""The package's layering: no import circles; the core, the planners and the harness import only downwards.

The import graph comes from grimp, which reads every import statement (those inside functions
too: a lazy import still closes a circle). grimp finds a package's modules on disk, so the graph
is built from a copy laid out as the wheel installs it (policies/ and scenarios/ inside marl_nav/).
"""

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

_GRAPH = r"""
import json, sys
import grimp
graph = grimp.build_graph("marl_nav", include_external_packages=True, cache_dir=None)
edges = {m: sorted(graph.find_modules_directly_imported_by(m)) for m in graph.modules if m.startswith("marl_nav")}
print(json.dumps(edges))
"""


@pytest.fixture(scope="module")
def imports(tmp_path_factory) -> dict[str, list[str]]:
    """module -> the modules it imports directly, for every module of the installed layout."""
    stage = tmp_path_factory.mktemp("layout")
    skip = shutil.ignore_patterns("__pycache__", "checkpoints")
    shutil.copytree(ROOT / "marl_nav", stage / "marl_nav", ignore=skip)
    for sub in ("policies", "scenarios"):
        shutil.copytree(ROOT / sub, stage / "marl_nav" / sub, ignore=skip)
    done = subprocess.run([sys.executable, "-c", _GRAPH], cwd=stage, capture_output=True, text=True, check=True)
    return json.loads(done.stdout)


def _reach(imports: dict[str, list[str]], start: str) -> dict[str, list[str]]:
    """Every module reachable from `start`, each with one import chain from `start` to it."""
    chains, todo = {start: [start]}, [start]
    while todo:
        module = todo.pop()
        for imported in imports.get(module, []):
            if imported not in chains:
                chains[imported] = [*chains[module], imported]
                todo.append(imported)
    return chains


def _circles(imports: dict[str, list[str]]) -> set[str]:
    circles = set()
    for module in imports:
        for imported in imports[module]:
            back = _reach(imports, imported).get(module)
            if back is not None and imported != module:
                circles.add(" -> ".join([module, *back]))
    return circles


def test_the_circle_finder_finds_circles():
    graph = {"a": ["b"], "b": ["c"], "c": ["a", "d"], "d": []}
    assert _circles(graph) == {"a -> b -> c -> a", "b -> c -> a -> b", "c -> a -> b -> c"}
    assert _circles({"a": ["b"], "b": ["c"], "c": []}) == set()


def test_the_layout_has_the_planners_and_scenarios(imports):
    assert {"marl_nav.policies.dqn", "marl_nav.policies.registry", "marl_nav.scenarios"} <= set(imports)
    assert "marl_nav.policies.registry" in _reach(imports, "marl_nav.evaluation.cells")


def test_no_import_circle(imports):
    circles = _circles(imports)
    assert not circles, "import circles:\n" + "\n".join(sorted(circles))


@pytest.mark.parametrize(
    ("layer", "forbidden"),
    [
        # the simulation core is pure: no torch, PettingZoo or Gymnasium, nothing built on top of it
        ("marl_nav.core", ["torch", "pettingzoo", "gymnasium", "tensordict", "torchrl", "marl_nav.policies"]),
        # a planner never depends on the harness that evaluates it, nor on the training loop
        ("marl_nav.policies", ["marl_nav.evaluation", "marl_nav.rl", "marl_nav.sweep", "marl_nav.commands"]),
        # the harness does not reach into training, sweeps or the CLI
        ("marl_nav.evaluation", ["marl_nav.rl", "marl_nav.sweep", "marl_nav.commands"]),
        # training knows nothing of the sweeps that run it; sweeps sit below the CLI
        ("marl_nav.rl", ["marl_nav.sweep", "marl_nav.commands"]),
        ("marl_nav.sweep", ["marl_nav.commands"]),
    ],
)
def test_layer_imports_only_downwards(imports, layer, forbidden):
    members = [m for m in imports if m == layer or m.startswith(layer + ".")]
    assert members
    for module in members:
        for reached, chain in _reach(imports, module).items():
            bad = [f for f in forbidden if reached == f or reached.startswith(f + ".")]
            assert not bad, f"{layer} imports {bad[0]}: {' -> '.join(chain)}"
