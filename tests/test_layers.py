"""The package's structure: no import circle between its modules, and no arrow back up.

Every ``sb3_hfql`` import is counted, at module level or inside a function (a function-local
import hides a circle; it does not remove it), except those under ``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "sb3_hfql"
# Old paths kept for one release (sb3_hfql._moved.alias): they point down at their new modules.
ALIASES = {
    "sb3_hfql.atomic_files",
    "sb3_hfql.bounded_npz",
    "sb3_hfql.safe_yaml",
    "sb3_hfql.serialization",
    "sb3_hfql.kernels",
    "sb3_hfql.rule_text",
    "sb3_hfql.rule_spec",
    "sb3_hfql.spaces_check",
    "sb3_hfql.observation_bounds",
    "sb3_hfql.rulebase.expansion",
}
# What each group of modules may not import: the layers above it.
FORBIDDEN = {
    "sb3_hfql.config": ("sb3_hfql.",),
    "sb3_hfql.rulebase": ("sb3_hfql.learning", "sb3_hfql.policies", "sb3_hfql.rollout", "sb3_hfql.hfql"),
    "sb3_hfql.learning": ("sb3_hfql.policies", "sb3_hfql.rollout", "sb3_hfql.hfql"),
    "sb3_hfql.files": ("sb3_hfql.policies", "sb3_hfql.rollout", "sb3_hfql.hfql", "sb3_hfql.cli"),
    "sb3_hfql.rules": ("sb3_hfql.policies", "sb3_hfql.rollout", "sb3_hfql.hfql", "sb3_hfql.cli"),
    "sb3_hfql.deploy": ("sb3_hfql.rollout", "sb3_hfql.hfql", "sb3_hfql.cli"),
    "sb3_hfql.policies": ("sb3_hfql.rollout", "sb3_hfql.hfql"),
    "sb3_hfql.rollout": ("sb3_hfql.hfql", "sb3_hfql.base"),
    "sb3_hfql.base": ("sb3_hfql.hfql", "sb3_hfql.rollout"),
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    hidden = {
        id(node)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        for stmt in block.body
        for node in ast.walk(stmt)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in hidden:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith("sb3_hfql")}
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("sb3_hfql"):
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}  # from pkg import module
    return found


GRAPH = {module_name(path): imports_of(path) for path in PACKAGE.rglob("*.py")}
MODULES = set(GRAPH)


def edges(module: str) -> set[str]:
    return {target for target in GRAPH[module] if target in MODULES and target != module}


def test_the_graph_is_read():
    assert {"sb3_hfql.hfql", "sb3_hfql.learning.kernels", "sb3_hfql.rulebase.index"} <= MODULES
    assert "sb3_hfql.learning.kernels" in edges("sb3_hfql.rollout")


def test_no_import_circle():
    state: dict[str, int] = {}

    def visit(module: str, path: list[str]) -> None:
        state[module] = 1
        for target in sorted(edges(module)):
            if target in ALIASES or module in ALIASES:
                continue
            if state.get(target) == 1:
                pytest.fail("import circle: " + " -> ".join([*path, module, target]))
            if target not in state:
                visit(target, [*path, module])
        state[module] = 2

    for module in sorted(MODULES):
        if module not in state:
            visit(module, [])


@pytest.mark.parametrize("group", sorted(FORBIDDEN))
def test_no_arrow_back_up(group):
    for module in sorted(MODULES):
        if module != group and not module.startswith(group + "."):
            continue
        if group == "sb3_hfql.config" and module != group:
            continue
        for target in edges(module):
            if target in ALIASES:
                continue
            up = [prefix for prefix in FORBIDDEN[group] if target.startswith(prefix) and target != module]
            assert not up, f"{module} imports {target}, a layer above it"
