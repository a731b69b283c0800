"""The public face: the names `import zccm` gives stay, and every public function or
constructor with more than two parameters takes its options by keyword, as zenoh's
``put(payload, *, ...)`` does."""

from __future__ import annotations

import ast

import zccm
from tests.conftest import ROOT

# a key's segments go left to right as in the key: keys.admin_events(deployment, instance)
POSITIONAL_BY_DESIGN = {"zccm/wire/keys.py"}
RELEASED = {"CallError", "CallTimeout", "Component", "Context", "DeviceError", "EventSink",
            "EventSource", "Facet", "Interface", "LifecycleError", "Message", "NotConnected",
            "PlanError", "ProviderUnavailable", "Receptacle", "RemoteError", "SetupError",
            "State", "Stopped", "ZccmError", "periodic"}


def test_the_public_names_stay() -> None:
    assert set(zccm.__all__) >= RELEASED
    assert all(hasattr(zccm, name) for name in zccm.__all__)


def positional_options(tree: ast.Module) -> list[str]:
    found = []

    def visit(node: ast.AST, owner: str | None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef) and not child.name.startswith("_"):
                visit(child, child.name)
            elif isinstance(child, ast.FunctionDef) and (
                    not child.name.startswith("_") or child.name == "__init__"):
                args = child.args
                positional = args.posonlyargs + args.args
                if owner and positional and positional[0].arg in ("self", "cls"):
                    positional = positional[1:]
                if len(positional) + len(args.kwonlyargs) > 2 and args.defaults \
                        and args.vararg is None:
                    found.append(f"{owner + '.' if owner else ''}{child.name}"
                                 f" (line {child.lineno})")

    visit(tree, None)
    return found


def test_options_are_keyword_only() -> None:
    offenders = []
    for path in sorted((ROOT / "zccm").rglob("*.py")):
        relative = str(path.relative_to(ROOT))
        if relative not in POSITIONAL_BY_DESIGN:
            offenders += [f"{relative}: {what}"
                          for what in positional_options(ast.parse(path.read_text()))]
    assert not offenders, "options to make keyword-only:\n" + "\n".join(offenders)


def test_the_readmes_component_and_plan_validate_and_work(tmp_path, monkeypatch) -> None:
    """The README's ten-line example is what a newcomer copies first: it must run."""
    import re
    import sys

    from zccm.deploy.plan import load_plan

    blocks = dict(re.findall(r"```(python|yaml)\n(.*?)```", (ROOT / "README.md").read_text(),
                             re.S))
    (tmp_path / "demo.py").write_text(blocks["python"])
    (tmp_path / "demo.yaml").write_text(blocks["yaml"])
    monkeypatch.syspath_prepend(str(tmp_path))
    plan = load_plan(tmp_path / "demo.yaml")
    assert set(plan.instances) == {"counter", "printer"}
    demo = sys.modules["demo"]
    counter = demo.Counter()
    counter.configure()
    counter.tick()
    counter.tick()
    assert [m.n for m in counter.context.outputs["count"]] == [1, 2]
    demo.Printer().on_count(demo.Count(n=3))
