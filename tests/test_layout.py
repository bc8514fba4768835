"""The package layout holds: imports go one way, modules stay small, the RL layer stays off pybullet."""

from __future__ import annotations

import ast
import itertools
from pathlib import Path

from conftest import REPO_ROOT

PACKAGE = REPO_ROOT / "wtkit"


def _modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def _unit(path: Path) -> str:
    """The package (or top-level module) a file belongs to: ``wtkit/rl/env.py`` -> ``rl``."""
    rel = path.relative_to(PACKAGE).parts
    return rel[0] if len(rel) > 1 else rel[0].removesuffix(".py")


def _imported_units(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
            [node.module] if isinstance(node, ast.ImportFrom) and node.module and node.level == 0 else [])
        for name in names:
            parts = name.split(".")
            if parts[0] == "wtkit" and len(parts) > 1:
                found.add(parts[1])
    return found


def _graph() -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for path in _modules():
        unit = _unit(path)
        graph.setdefault(unit, set()).update(_imported_units(path) - {unit})
    return graph


def test_no_package_imports_one_that_imports_it_back() -> None:
    graph = _graph()
    reach = {u: set(v) for u, v in graph.items()}
    for _ in range(len(reach)):  # transitive closure
        for targets in reach.values():
            targets |= set(itertools.chain.from_iterable(reach.get(t, ()) for t in list(targets)))
    cycles = sorted(u for u, targets in reach.items() if u in targets)
    assert cycles == [], f"import cycles through {cycles}: {graph}"
    assert graph["viz"] <= {"errors", "fsio", "config"}  # viz only draws
    assert not graph["detect"] & {"data", "eval", "training", "rl", "viz"}  # the inference library stands alone
    assert not graph["sim"] & {"rl", "detect", "data"}


def test_no_module_over_500_lines() -> None:
    long = {str(p.relative_to(REPO_ROOT)): n for p in _modules()
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 500}
    assert long == {}


def _imports_pybullet(node: ast.AST) -> bool:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        names = [node.module or ""]
    else:
        return getattr(getattr(node, "func", None), "id", "") == "import_pybullet"  # the sim's lazy loader
    return any(n.split(".")[0] == "pybullet" for n in names)


def test_only_the_sim_package_imports_pybullet() -> None:
    offenders = [f"{p.relative_to(REPO_ROOT)}:{node.lineno}" for p in _modules() if _unit(p) != "sim"
                 for node in ast.walk(ast.parse(p.read_text(encoding="utf-8"))) if _imports_pybullet(node)]
    assert offenders == []


def test_rl_layer_reads_no_private_simulator_state() -> None:
    offenders = [f"{p.name}:{node.lineno} .{node.attr}" for p in sorted((PACKAGE / "rl").rglob("*.py"))
                 for node in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
                 if isinstance(node, ast.Attribute) and node.attr in ("_sim", "client", "_camera")]
    assert offenders == []
