"""Every option of every command under fuzzing: a value is taken within its documented range
or refused with a usage line (exit 2), never a traceback; and no option takes a bare number.
`validate` also runs on any text as an override or a domain.
Short in `make test` (30 values an option); `make fuzz` runs 4000 each.
"""

from __future__ import annotations

import argparse
import math
import os
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.conftest import ROOT
from zccm.cli.main import main, parser
from zccm.cli.terminal import escaped_output

# per option, of which there are 33: a fifth of the loaders' count
EXAMPLES = max(1, int(os.environ.get("ZCCM_FUZZ_EXAMPLES", "150")) // 5)
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
NUMBERS = st.sampled_from(["0", "-0", "1", "-1", "1e300", "-1e300", "1e-300", "nan", "inf",
                           "-inf", "65536", "99999999", "1" + "0" * 5000, "0x10", "1_000",
                           " 5", "5 ", "", "1e6", "1e7", "1e8", "0.0000001", "\x1b[2J"])
VALUES = st.one_of(NUMBERS, st.text(max_size=30), st.text(min_size=500, max_size=600))
PLAN = str(ROOT / "deployments" / "hello.yaml")


TOP = parser()


def verbs() -> dict[str, argparse.ArgumentParser]:
    top = TOP
    action = next(a for a in top._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def options() -> list[tuple[str, argparse.Action]]:
    return [(verb, action) for verb, sub in sorted(verbs().items()) for action in sub._actions
            if action.option_strings and (action.type is not None or action.choices)]


def positionals(verb: str) -> list[str]:
    sub = verbs()[verb]
    out = []
    for action in sub._actions:
        if not action.option_strings and action.nargs not in ("?", "*"):
            out.append(sorted(action.choices)[0] if action.choices else "x")
    return out


def test_no_option_takes_a_bare_number() -> None:
    """A number option has a range (zccm/cli/arguments.py): int or float would take 1e300."""
    bare = [f"{verb} {action.option_strings[0]}" for verb, action in options()
            if action.type in (int, float)]
    assert not bare, bare


@pytest.mark.parametrize(("verb", "action"), options(),
                         ids=[f"{v} {a.option_strings[-1]}" for v, a in options()])
@FUZZ
@given(value=VALUES)
def test_an_option_takes_a_value_in_its_range_or_says_why(
        verb: str, action: argparse.Action, value: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    argv = [verb, *positionals(verb), f"{action.option_strings[-1]}={value}"]
    try:
        with escaped_output():  # as main() prints
            parsed = TOP.parse_args(argv)
    except SystemExit as exit_:
        assert exit_.code == 2
        err = capsys.readouterr().err
        assert "error:" in err and "Traceback" not in err and "\x1b" not in err
        return
    taken: Any = getattr(parsed, action.dest)
    if isinstance(taken, list):
        taken = taken[-1]
    if isinstance(taken, float | int) and not isinstance(taken, bool):
        assert math.isfinite(taken) and abs(taken) <= 1e9, (argv, taken)


@pytest.mark.parametrize("option", ["--set", "--domain"])
@FUZZ
@given(value=st.one_of(VALUES, st.sampled_from([
    "talker.rate=1e300", "talker.rate=!!float x", "a.b.c.d=1", "=", "x=" + "[" * 100,
    "talker.rate=2026-02-30", "/dev/zero", "/dev/null", "/", "/proc/self/mem"])))
def test_validate_takes_any_text_as_an_override_or_a_domain(
        option: str, value: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", PLAN, f"{option}={value}"]) in (0, 2)
    err = capsys.readouterr().err
    assert "Traceback" not in err


@pytest.mark.parametrize("argv", [["pub", "k", "{}", "--count=--"],
                                  ["topic", "echo", "k", "--count=--"],
                                  ["replay", "f.mcap", "--topics=--"]])
def test_a_double_dash_is_no_value(argv: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    """argparse gives ``--option=--`` an empty list past its type; zccm's parser refuses it
    (hypothesis found ``pub --count=--`` reaching the verb as ``[]``)."""
    with pytest.raises(SystemExit) as exit_, escaped_output():
        TOP.parse_args(argv)
    assert exit_.value.code == 2
    assert "expected a value, got '--'" in capsys.readouterr().err
