"""The house's floors: no import cycle among pipeline modules, and no module imports from a floor above its own
(static imports, at module level or inside functions)."""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# the floors, bottom up; a module may import its own package and the packages of lower floors
FLOORS = [
    {"errors", "schemas", "kernel_cache", "dispatch"},
    {"io", "config", "reduce"},
    {"params", "scenarios", "vehicle", "geometry", "parallel", "batches"},
    {"control"},
    {"expert"},
    {"symbols", "flightlogs"},
    {"worldmodel"},
    {"inference"},
    {"baselines"},
    {"evaluation"},
    {"reports"},
    {"stages"},
    {"cli"},
]
FLOOR = {pkg: i for i, floor in enumerate(FLOORS) for pkg in floor}


def _modules() -> dict[str, Path]:
    out = {}
    for p in (ROOT / "pipeline").rglob("*.py"):
        parts = p.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    g: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "pipeline":
                for a in node.names:
                    g[m].add(f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in mods else node.module)
            elif isinstance(node, ast.Import):
                g[m].update(a.name for a in node.names if a.name in mods)
    return {m: {t for t in ts if t in mods and t != m} for m, ts in g.items()}


def _package(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "pipeline"


def test_every_package_has_a_floor():
    pkgs = {_package(m) for m in _modules()} - {"pipeline"}
    assert pkgs <= set(FLOOR), f"packages without a floor: {sorted(pkgs - set(FLOOR))}"


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} -> {t}" for m, ts in g.items() if _package(m) != "pipeline" for t in ts
                  if _package(t) != _package(m) and FLOOR.get(_package(t), -1) > FLOOR[_package(m)])


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one module (the graph is small: recursion is fine)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_module_imports_from_a_floor_above_its_own():
    up = upward_imports(_graph())
    assert not up, "upward imports:\n" + "\n".join(up)


def test_no_import_cycle():
    found = cycles(_graph())
    assert not found, f"import cycles: {found}"


def test_the_checks_see_a_planted_cycle_and_a_planted_upward_import():
    g = _graph()
    planted = {**g, "pipeline.io": g["pipeline.io"] | {"pipeline.reports.report"}}
    assert upward_imports(planted) == ["pipeline.io -> pipeline.reports.report"]
    assert cycles(planted)                      # reports.report imports io: a cycle through the planted edge
