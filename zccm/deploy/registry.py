"""Finding component types: by short name through entry points, or by ``module:Class``."""

from __future__ import annotations

import importlib
import sys
from importlib.metadata import entry_points
from pathlib import Path

from zccm.errors import UnknownType
from zccm.model.component import Component

GROUP = "zccm.components"


def known_types() -> dict[str, str]:
    """Short name -> ``module:Class`` of every registered component type."""
    return {ep.name: ep.value for ep in entry_points(group=GROUP)}


def add_search_path(folder: Path) -> None:
    """Let ``module:Class`` find modules beside a plan file, as a script finds its neighbours."""
    text = str(folder.resolve())
    if text not in sys.path:
        sys.path.insert(0, text)


def resolve(name: str) -> type[Component]:
    target = name if ":" in name else known_types().get(name)
    if target is None:
        known = ", ".join(sorted(known_types())) or "none installed"
        raise UnknownType(
            f"unknown component type '{name}' (registered: {known}; or give module:Class)"
        )
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UnknownType(
            f"component type '{name}': cannot import module '{module_name}': {exc}") from None
    except (Exception, SystemExit) as exc:  # a module that fails to import: a plan problem
        raise UnknownType(
            f"component type '{name}': module '{module_name}' failed to import:"
            f" {type(exc).__name__}: {exc}"
        ) from None
    cls = getattr(module, attr, None)
    if not (isinstance(cls, type) and issubclass(cls, Component)):
        raise UnknownType(
            f"component type '{name}': '{attr}' in '{module_name}' is not a Component")
    return cls
