"""PPO on the steering task and its policy driving the plan; skipped without the extra."""

from __future__ import annotations

import importlib
import importlib.util
import json
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
import pytest

from tests.conftest import ROOT, Processes

if importlib.util.find_spec("stable_baselines3") is None:  # before the env: it needs gymnasium
    pytest.skip("the baselines extra is not installed: pip install torch==2.13.0 && "
                "pip install -e '.[baselines]'", allow_module_level=True)

from zccm.sim.steering_env import SteeringTask

if TYPE_CHECKING:
    from zccm.algorithms.ppo import Trained

# one worker runs them all, so the policy they share is trained once (tests/conftest.py)
pytestmark = pytest.mark.xdist_group("ppo")


@pytest.fixture(scope="module")
def ppo() -> ModuleType:
    """Imported when a test here runs, not when the suite is collected: torch takes two
    seconds to import in each of the suite's workers."""
    return importlib.import_module("zccm.algorithms.ppo")


@pytest.fixture(scope="module")
def matched(ppo: ModuleType, tmp_path_factory: pytest.TempPathFactory) -> tuple[Trained, Path]:
    trained = ppo.train(SteeringTask(), ppo.BUDGETS["matched"], seed=0)
    return trained, ppo.save(trained, tmp_path_factory.mktemp("policy") / "h1")


def test_the_matched_budget_is_the_thesis_observations_in_many_updates(
        ppo: ModuleType, matched: tuple[Trained, Path]) -> None:
    trained, _ = matched
    assert trained.observations == 2926
    budget = ppo.BUDGETS["matched"]
    assert budget.observations // budget.n_steps >= 10  # updates, not one at the very end
    assert trained.model.n_steps == budget.n_steps


def test_a_saved_policy_carries_its_task_and_acts_the_same(
        ppo: ModuleType, matched: tuple[Trained, Path]) -> None:
    trained, path = matched
    model, task = ppo.load(path)
    assert task == trained.task
    s = np.array([-1.0, 0.3, 0.5])
    assert ppo.act(model, s) == pytest.approx(ppo.act(trained.model, s))
    distance, reason, steps = ppo.evaluate(model, task)
    assert np.isfinite(distance) and reason in ("goal line", "out of bounds", "step limit")
    assert 0 < steps <= task.max_steps


def test_a_file_that_is_not_a_policy_is_named(ppo: ModuleType, tmp_path: Path) -> None:
    bad = tmp_path / "bad.zip"
    bad.write_text("not a zip")
    with pytest.raises(ppo.SetupError, match=r"bad\.zip: not a zccm PPO policy"):
        ppo.load(bad)
    with pytest.raises(ppo.SetupError, match=r"missing\.zip: cannot read the policy"):
        ppo.load(tmp_path / "missing.zip")


def test_the_policy_drives_the_plan_as_it_drove_the_env(
        ppo: ModuleType, procs: Processes, tmp_path: Path,
        matched: tuple[Trained, Path]) -> None:
    trained, path = matched
    expected, reason, _ = ppo.evaluate(trained.model, trained.task)
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1_ppo.yaml"),
                       "--set", f"controller.policy={path}", "--out", str(tmp_path),
                       timeout=180)
    report = json.loads((tmp_path / "report.json").read_text())
    # the matched budget's policy may end too far away: that is a failed run, exit 1
    assert result.returncode == (0 if report["success"] else 1), result.stderr[-3000:]
    [run] = report["runs"]
    assert run["reason"] == ("goal line reached" if reason == "goal line" else run["reason"])
    # the plan acts on 100 Hz observations, the env on its own steps: near, not equal
    assert run["final_distance"] == pytest.approx(expected, abs=0.05)


def test_a_missing_policy_is_refused_before_launch(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("launch", str(ROOT / "deployments" / "thesis_h1_ppo.yaml"),
                       "--set", f"controller.policy={tmp_path / 'none.zip'}",
                       "--out", str(tmp_path))
    assert result.returncode == 2
    assert "none.zip: no such policy file" in result.stderr
    assert "Traceback" not in result.stderr
