"""A recording's plan launched with some instances replaced by their recorded outputs:
`zccm replay --replace`, which reruns the rest of a run against what was recorded."""

from __future__ import annotations

import threading
from functools import partial
from pathlib import Path
from typing import Any

from zccm.data.mcapfile import RecordingError, summarise
from zccm.data.recording import Recorder, run_metadata
from zccm.data.replay import Player, ReplayStats
from zccm.deploy.domain import Domain
from zccm.deploy.plan import load_plan
from zccm.errors import ZccmError
from zccm.launch.launcher import Launcher
from zccm.model.message import load_json
from zccm.wire import keys


def replay_replacing(recording: Path, replaced: set[str], *, domain: Domain, out_dir: Path,
                     linger: float, record: Path | None = None, domain_file: str | None = None,
                     **playing: Any) -> tuple[int, ReplayStats | None]:
    """Launch the plan ``recording`` was made from without ``replaced``, and replay their
    outputs into the rest; the launch's exit code and the replay's counts. ``playing``:
    the Player's options (rate, topics, exclude, start, end, remap, timing); ``linger``:
    seconds the graph runs on after the replay; ``record``: a recording of the new run."""
    stored = summarise(recording).metadata.get("zccm", {})
    source = stored.get("plan_path")
    if not source or not Path(source).exists():
        raise RecordingError(f"{recording}: --replace needs the recording's plan, and "
                             f"{source or 'no plan'} is not there")
    overrides, variables = (_stored_list(recording, stored, name)
                            for name in ("overrides", "variables"))
    plan = load_plan(source, overrides=overrides, variables=variables)
    outputs = [keys.outputs(plan.name, name) for name in replaced]
    clock = plan.clock is not None and plan.clock.source in replaced
    outcome: dict[str, Any] = {}

    def play(launcher: Launcher) -> None:
        assert launcher.session is not None

        def run() -> None:
            player = Player(launcher.session, recording, clock=clock, stop=launcher.stop,
                            within=outputs, **playing)
            try:
                outcome["stats"] = player.run()
            except ZccmError as exc:
                outcome["error"] = str(exc)
            launcher.stop.wait(linger)
            launcher.stop.set()

        threading.Thread(target=run, name="zccm-replay", daemon=True).start()

    recorder = None
    if record is not None:
        metadata = run_metadata(plan, domain_file) | {
            "replayed_from": str(recording.resolve())}
        recorder = partial(Recorder, path=record, deployment=plan.name, metadata=metadata,
                           inputs=(recording, plan.source))
    launcher = Launcher(plan, domain, out_dir, record=recorder, replaced=replaced,
                        on_active=play)
    code = launcher.run()
    if "error" in outcome:
        raise ZccmError(outcome["error"])
    return code, outcome.get("stats")


def _stored_list(recording: Path, stored: dict[str, str], name: str) -> list[str]:
    """The ``--set`` or ``--var`` settings a recording's run was launched with."""
    try:
        values = load_json(stored.get(name, "[]"))
    except ValueError as exc:
        raise RecordingError(f"{recording}: its stored {name} are not JSON: {exc}") from None
    if not isinstance(values, list) or not all(isinstance(v, str) for v in values):
        raise RecordingError(f"{recording}: its stored {name} are not a list of texts")
    return values
