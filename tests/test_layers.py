"""The layer order of DESIGN.md: imports only go down (lazy imports inside functions count
too), and no module-level import cycle anywhere. Read from the source (ast), nothing imported."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

LAYERS = ("core", "sim", "store", "experiments", "bridge", "console", "ddpc")
"""Bottom to top; ``layouts`` sits beside ``console``."""
RANK = {**{p: i for i, p in enumerate(LAYERS)}, "layouts": LAYERS.index("console")}

UPWARD_ALLOWED: dict[str, frozenset[str]] = {}
"""Known upward imports (importer module -> imported modules) still to be removed: none."""


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in RANK:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def _imports(f: Path, top_level_only: bool) -> set[str]:
    tree = ast.parse(f.read_text(encoding="utf-8"))
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names: set[str] = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_imports_only_go_down_the_layers():
    mods = _modules()
    assert {m.split(".")[0] for m in mods} == set(RANK), "a layer package is missing"
    upward = []
    for mod, f in sorted(mods.items()):
        mine = RANK[mod.split(".")[0]]
        for name in sorted(_imports(f, top_level_only=False)):
            top = name.split(".")[0]
            allowed = UPWARD_ALLOWED.get(mod, frozenset())
            if top in RANK and RANK[top] > mine and name in mods and name not in allowed:
                upward.append(f"{mod} imports {name}")
    assert upward == [], "imports going up the layers (DESIGN.md):\n" + "\n".join(upward)


def test_no_module_level_import_cycle():
    mods = _modules()
    graph = {m: {n for n in _imports(f, top_level_only=True) if n in mods and n != m}
             for m, f in mods.items()}  # fmt: skip
    cycles, seen = [], set()

    def visit(m: str, path: list[str]) -> None:
        if m in path:
            cycles.append([*path[path.index(m):], m])
            return
        if m in seen:
            return
        for n in sorted(graph[m]):
            visit(n, [*path, m])
        seen.add(m)

    for m in sorted(graph):
        visit(m, [])
    assert cycles == [], "module-level import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)
