"""The folders of zccm/ are its layers: each imports only from those below it, never the
application, and no module imports itself back through others (the map in docs/runtime.md)."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.conftest import ROOT

PACKAGE = ROOT / "zccm"
# lowest first; a module may import its own layer and those before it
LAYERS = ["errors", "files", "model", "wire", "deploy", "security", "runtime", "data", "launch",
          "cli"]
FACES = {"zccm", "zccm.__main__"}  # the public API and `python -m zccm`, above every layer
APPLICATION = ("zccm.components", "zccm.algorithms", "zccm.interfaces", "zccm.sim")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path, name: str) -> set[str]:
    """Every zccm module ``path`` imports, at the top, in a function or for type checking."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                base = f"{anchor}.{base}" if base else anchor
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}
    return {m for m in found if m.startswith("zccm") and m in MODULES}


MODULES = {module_name(p): p for p in PACKAGE.rglob("*.py")}


def layer_of(name: str) -> int:
    part = name.split(".")[1] if "." in name else name
    return LAYERS.index(part)


def test_every_module_is_in_a_layer() -> None:
    strays = [n for n in MODULES if n not in FACES and n.split(".")[1] not in LAYERS]
    assert not strays, f"modules outside the layers of {LAYERS}: {strays}"


def test_imports_run_down_the_layers_and_never_to_the_application() -> None:
    upward = []
    for name, path in MODULES.items():
        for target in imported(path, name):
            if target.startswith(APPLICATION):
                upward.append(f"{name} imports the application's {target}")
            elif name not in FACES and target not in FACES \
                    and layer_of(target) > layer_of(name):
                upward.append(f"{name} ({LAYERS[layer_of(name)]}) imports {target}"
                              f" ({LAYERS[layer_of(target)]})")
    assert not upward, "\n".join(upward)


def test_no_import_circles() -> None:
    graph = {name: imported(path, name) - FACES - {name} for name, path in MODULES.items()}
    circles: list[list[str]] = []
    done: set[str] = set()

    def visit(name: str, trail: list[str]) -> None:
        if name in trail:
            circles.append([*trail[trail.index(name):], name])
            return
        if name in done:
            return
        for target in sorted(graph[name]):
            visit(target, [*trail, name])
        done.add(name)

    for name in sorted(graph):
        visit(name, [])
    assert not circles, "\n".join(" -> ".join(c) for c in circles)
