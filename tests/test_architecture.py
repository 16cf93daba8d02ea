"""The layers of the packages, checked from the source with ``ast``.

engine (``hrdanger``) <- data (``hrdanger.datasets``) <- planner (``planner``) <- sim
(``planner.sim``) <- app (``planner.app``): a module imports only its own layer and the layers
below it, the module-level import graph has no cycle, no function imports a project module
(a local import would hide a cycle or an upward arrow), and no module imports a name that starts
with an underscore from another module. ``docs/architecture.md`` describes the same layers.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("hrdanger", "planner")
LAYERS = ("engine", "data", "planner", "sim", "app")


def layer(module: str) -> str:
    if module.startswith("hrdanger.datasets"):
        return "data"
    if module.startswith("hrdanger"):
        return "engine"
    if module.startswith("planner.sim"):
        return "sim"
    if module.startswith("planner.app"):
        return "app"
    return "planner"


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = modules()


def resolve(name: str) -> str | None:
    """The project module an import of ``name`` loads (the longest known prefix), if any."""
    parts = name.split(".")
    while parts:
        cand = ".".join(parts)
        if cand in MODULES:
            return cand
        parts.pop()
    return None


def imports(module: str, path: Path):
    """``(node, imported module, names, top_level)`` for each import of a project module."""
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    top = {id(n) for n in tree.body}
    # imports under `if TYPE_CHECKING:` or `try:` at module level count as module level
    for n in tree.body:
        if isinstance(n, ast.If | ast.Try):
            top |= {id(m) for m in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                target = resolve(alias.name)
                if target:
                    out.append((node, target, [], id(node) in top))
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split(".")
                base = base if is_pkg else base[:-1]
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            target = resolve(name)
            if not target:
                continue
            names = [a.name for a in node.names]
            # `from pkg import module` imports that module
            subs = [resolve(f"{name}.{a}") for a in names]
            for sub in subs:
                if sub and sub != target:
                    out.append((node, sub, [], id(node) in top))
            plain = [a for sub, a in zip(subs, names) if not (sub and sub != target)]
            if plain:
                out.append((node, target, plain, id(node) in top))
    return out


GRAPH = {m: imports(m, p) for m, p in MODULES.items()}


def test_the_packages_are_found():
    assert "hrdanger" in MODULES and "planner" in MODULES
    assert {layer(m) for m in MODULES} == set(LAYERS)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_upward_imports(module):
    mine = LAYERS.index(layer(module))
    bad = [
        f"line {node.lineno}: {target}"
        for node, target, _, _ in GRAPH[module]
        if LAYERS.index(layer(target)) > mine
    ]
    assert not bad, f"{module} ({layer(module)}) imports a higher layer: {bad}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_function_local_project_imports(module):
    bad = [f"line {node.lineno}: {t}" for node, t, _, top in GRAPH[module] if not top]
    assert not bad, f"{module} imports project modules inside functions: {bad}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_names_from_other_modules(module):
    bad = [
        f"line {node.lineno}: {target}.{name}"
        for node, target, names, _ in GRAPH[module]
        for name in names
        if name.startswith("_") and target != module
    ]
    assert not bad, f"{module} imports private names: {bad}"
    private = [p for p in module.split(".") if p.startswith("_")]
    assert not private, f"{module}: module names with a leading underscore are private"


def test_no_import_cycles():
    edges = {m: {t for _, t, _, top in GRAPH[m] if top and t != m} for m in MODULES}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in sorted(edges[m]):
            if state.get(t) == 1:
                cycle = stack[stack.index(t) :] + [t]
                raise AssertionError(f"import cycle: {' -> '.join(cycle)}")
            if state.get(t) is None:
                visit(t)
        stack.pop()
        state[m] = 2

    for m in sorted(MODULES):
        if m not in state:
            visit(m)
