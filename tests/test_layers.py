"""Imports run one way (../shared/DESIGN.md): stages -> {training, evaluation} -> {collectors,
tuner} -> policies -> {modules, losses} -> envs -> {config, io, params}; no module imports
itself back through a circle. Checked from the source (every import, also inside functions)."""

from __future__ import annotations

import ast
from pathlib import Path

PTDRL = Path(__file__).resolve().parents[1] / "ptdrl"

# Rank of each part of the package: a module may import only parts of a lower rank or its own
# part. Inside envs, world knows nothing of navstack, navstack nothing of the task (NavEnv).
RANKS: dict[str, float] = {
    "ptdrl": -1,  # the package's __init__ (no imports of its own)
    "ptdrl.config": 0,
    "ptdrl.devices": 0,
    "ptdrl.io": 0,
    "ptdrl.params": 0,
    "ptdrl.provenance": 0,
    "ptdrl.stage_lock": 0,
    "ptdrl.envs.compiling": 1.0,
    "ptdrl.envs.lookup": 1.0,
    "ptdrl.envs.processes": 1.0,
    "ptdrl.envs.world": 1.1,
    "ptdrl.envs.navstack": 1.2,
    "ptdrl.envs": 1.3,
    "ptdrl.modules": 2.0,
    "ptdrl.losses": 2.1,
    "ptdrl.policies": 3.0,
    "ptdrl.collectors": 3.1,
    "ptdrl.tuner": 3.1,
    "ptdrl.training": 4.0,
    "ptdrl.evaluation": 4.0,
    "ptdrl.stages": 5.0,
    "ptdrl.ros": 5.0,  # the ROS 1 node (deployment): the tuner on a robot; nothing imports it
    "ptdrl.pipeline": 6.0,
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PTDRL.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _part(module: str) -> str:
    """The longest prefix of ``module`` that RANKS names."""
    name = module
    while name not in RANKS:
        if "." not in name:
            raise AssertionError(f"{module}: no layer in RANKS (add it to tests/test_layers.py)")
        name = name.rpartition(".")[0]
    return name


def _imports(path: Path) -> set[str]:
    """The ptdrl modules that ``path`` imports (absolute and relative imports)."""
    tree = ast.parse(path.read_text(), str(path))
    package = _module_name(path) if path.name == "__init__.py" else _module_name(path.parent)
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.split(".")[0] == "ptdrl"}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            if module.split(".")[0] == "ptdrl":
                out.add(module)
    return out


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in sorted(PTDRL.rglob("*.py"))}


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """``"a -> b"`` for every import of a part of a higher (or the same, other) rank."""
    bad = []
    for module, targets in graph.items():
        src = _part(module)
        for target in sorted(targets):
            dst = _part(target)
            if dst != src and RANKS[dst] >= RANKS[src]:
                bad.append(f"{module} -> {target}")
    return bad


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Import circles between modules (each reported once, from its smallest member)."""
    modules = set(graph)

    def resolve(name: str) -> str | None:
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    edges = {m: {t for t in map(resolve, graph[m]) if t and t != m} for m in graph}
    found, seen = [], set()
    for start in sorted(edges):
        stack = [(start, [start])]
        while stack:
            node, path = stack.pop()
            for nxt in edges[node]:
                if nxt == start:
                    key = frozenset(path)
                    if key not in seen and min(path) == start:
                        seen.add(key)
                        found.append([*path, start])
                elif nxt not in path and nxt > start:
                    stack.append((nxt, [*path, nxt]))
    return found


def test_imports_run_downward():
    bad = upward_imports(_graph())
    assert not bad, "imports that run upward or sideways:\n" + "\n".join(bad)


def test_no_import_cycles():
    assert not cycles(_graph()), cycles(_graph())


def test_the_checks_catch_an_upward_import_and_a_cycle():
    """The checkers themselves, on a hand-made graph."""
    graph = {
        "ptdrl.envs.nav_env": {"ptdrl.training.ddqn"},  # envs -> training: upward
        "ptdrl.training.ddqn": {"ptdrl.evaluation.report"},  # sideways
        "ptdrl.evaluation.report": {"ptdrl.envs.nav_env"},
        "ptdrl.modules.vae": {"ptdrl.envs.nav_env"},
    }
    assert upward_imports(graph) == [
        "ptdrl.envs.nav_env -> ptdrl.training.ddqn",
        "ptdrl.training.ddqn -> ptdrl.evaluation.report",
    ]
    assert cycles(graph) == [
        [
            "ptdrl.envs.nav_env",
            "ptdrl.training.ddqn",
            "ptdrl.evaluation.report",
            "ptdrl.envs.nav_env",
        ]
    ]
