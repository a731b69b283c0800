"""The plan and domain loaders under fuzzing: whatever the text, a plan or a PlanError.

Short in `make test` (ZCCM_FUZZ_EXAMPLES, default 150 per property); `make fuzz` runs 20000.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from zccm.deploy.domain import load_domain
from zccm.deploy.plan import check
from zccm.deploy.yamlsrc import parse
from zccm.errors import PlanError

EXAMPLES = int(os.environ.get("ZCCM_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

leaves = st.one_of(st.none(), st.booleans(), st.integers(), st.floats(), st.text(max_size=12))
values = st.recursive(leaves, lambda inner: st.one_of(
    st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=8), inner, max_size=4)),
    max_leaves=20)
names = st.one_of(st.sampled_from(["talker", "listener", "calculator", "clock"]),
                  st.text(max_size=8))
instance = st.fixed_dictionaries(
    {"type": st.one_of(st.sampled_from(["demo_components:Talker", "demo_components:Listener",
                                        "demo_components:Calculator", "PioneerSim",
                                        "demo_components:Nothing"]), values)},
    optional={"node": st.one_of(names, values), "attributes": st.one_of(
        st.dictionaries(st.sampled_from(["rate", "limit", "expect", "x"]), leaves), values),
        "restart": st.one_of(st.sampled_from(["never", "on-failure", "always"]), values),
        "finite": values, "max_restarts": values, "backoff": values})
connection = st.one_of(
    st.fixed_dictionaries({"from": st.one_of(st.sampled_from(["talker.count", "x.y"]), values),
                           "to": st.one_of(st.sampled_from(["listener.count", "talker.count"]),
                                           st.lists(values, max_size=3), values)}),
    st.fixed_dictionaries({"uses": values, "provides": values}), values)
plans = st.fixed_dictionaries(
    {"name": st.one_of(st.just("fuzz"), values),
     "instances": st.one_of(st.dictionaries(names, instance, max_size=4), values)},
    optional={"connections": st.one_of(st.lists(connection, max_size=4), values),
              "clock": st.one_of(st.fixed_dictionaries(
                  {"source": st.one_of(names, values)},
                  optional={"rate": leaves, "step": leaves, "lead": leaves}), values),
              "extra": values})


def must_be_a_plan_or_its_error(text: str) -> None:
    try:
        check(parse(text, "fuzz.yaml"), set())
    except PlanError as exc:
        assert exc.problems and all(isinstance(p, str) and p for p in exc.problems)


@FUZZ
@given(st.text(max_size=300))
def test_any_text(text: str) -> None:
    must_be_a_plan_or_its_error(text)


@FUZZ
@given(plans)
def test_plan_shaped_documents(document: dict[str, Any]) -> None:
    must_be_a_plan_or_its_error(yaml.safe_dump(document))


@FUZZ
@given(st.text(alphabet="[]{}:,-&*!|>'\"#%@ \n\tab01", max_size=200))
def test_yaml_punctuation(text: str) -> None:
    must_be_a_plan_or_its_error(text)


@FUZZ
@given(st.one_of(st.binary(max_size=200), values.map(lambda v: yaml.safe_dump(v).encode())))
def test_domain_files(tmp_path_factory: Any, content: bytes) -> None:
    path = Path(tmp_path_factory.mktemp("domain")) / "domain.yaml"
    path.write_bytes(content)
    try:
        load_domain(path)
    except PlanError as exc:
        assert exc.problems
