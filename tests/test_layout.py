"""The package's layout holds: imports flow one way between its rooms, and no module cycle."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "service" / "ctxtree"

# Lowest first. A module may import modules of its own layer or below, never above.
LAYERS: dict[str, int] = {
    "config": 0,
    "families": 0,
    "console": 0,
    "faults": 0,
    "interrupts": 0,
    "parquet_reads": 0,
    "provenance": 1,
    "integrity": 1,
    "lease": 2,
    "run_dir": 1,
    "storage_errors": 1,
    "ray_session": 1,
    "statistics": 1,
    "envs": 2,
    "models": 3,
    "training": 4,
    "tree": 5,
    "experiments": 6,
    "serving": 7,
    "job": 8,
    "summary": 8,
    "run_status": 8,
    "cli": 9,
    "__main__": 9,
    "__init__": 9,
}


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        if parts[-1] == "__init__" and len(parts) > 1:
            parts = parts[:-1]
        out[".".join(("ctxtree", *parts))] = path
    return out


def _imports(path: Path, name: str) -> set[str]:
    """Every ctxtree module ``name`` imports, at the top or inside a function."""
    found = set()
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("ctxtree")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            if base.startswith("ctxtree"):
                found.add(base)
                found |= {f"{base}.{a.name}" for a in node.names}
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {
        name: {m for m in _imports(path, name) if m in modules and m != name}
        for name, path in modules.items()
    }


def _layer(module: str) -> int:
    room = module.split(".")[1] if "." in module else "__init__"
    return LAYERS[room]


def test_every_room_has_a_layer():
    rooms = {m.split(".")[1] for m in _modules() if "." in m}
    assert rooms <= set(LAYERS), f"unlisted rooms: {rooms - set(LAYERS)}"


def test_imports_never_run_up_a_layer():
    upward = [
        f"{src} imports {dst}"
        for src, dsts in _graph().items()
        for dst in dsts
        if _layer(dst) > _layer(src) and not dst.startswith(f"{src}.")
    ]
    assert not upward, "\n".join(upward)


def test_acting_does_not_import_statistics():
    graph = _graph()
    for src in graph:
        if src.startswith("ctxtree.training"):
            banned = ("ctxtree.experiments", "ctxtree.statistics")
            assert not any(d.startswith(banned) for d in graph[src]), src


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph[node]):
            if nxt.startswith(f"{node}."):  # a package importing its own modules
                continue
            if state.get(nxt) == 1:
                cycle = [*path[path.index(nxt) :], nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node)


def test_every_module_imports_in_a_fresh_interpreter():
    names = sorted(m for m in _modules() if not m.endswith("__main__"))
    code = f"import importlib\nfor m in {names!r}:\n    importlib.import_module(m)\nprint('ok')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip().endswith("ok"), done.stderr[-2000:]
