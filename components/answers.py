"""Which MotionDone an instance acts on: only the answer to a move it sent itself.

Every commander of a robot hears every MotionDone the robot sends (the plan fans them out),
and a host on the domain can publish one too. An answer names the command's sender and seq
(thesis.VelocityCommand): one addressed to another instance is that instance's and passes
by; one that names this instance but no move it still awaits (a repeat, an old seq, a
forgery), or that names no sender, is dropped and counted, never acted on.
"""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

from zccm import Component, EventSink
from zccm.interfaces.thesis import MotionDone


def answers_own_move(component: Component, port: EventSink[Any], done: MotionDone,
                     awaited: Collection[int]) -> bool:
    if done.sender and done.sender != component.name:
        return False
    if done.sender == component.name and done.seq in awaited:
        return True
    waiting = ", ".join(str(seq) for seq in sorted(awaited)) or "none"
    component.reject(port, f"MotionDone seq {done.seq} from sender {done.sender or '(none)'!r} "
                     f"answers no move of {component.name} (awaiting: {waiting})")
    return False
