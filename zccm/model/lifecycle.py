"""The lifecycle of an instance, written down as states and the transitions between them."""

from __future__ import annotations

from enum import StrEnum

from zccm.errors import LifecycleError


class State(StrEnum):
    CREATED = "created"
    CONFIGURED = "configured"
    ACTIVE = "active"
    PASSIVE = "passive"
    REMOVED = "removed"
    ERROR = "error"
    FINISHED = "finished"


class Transition(StrEnum):
    CONFIGURE = "configure"
    ACTIVATE = "activate"
    PASSIVATE = "passivate"
    REMOVE = "remove"


# FINISHED is ACTIVE whose work is done: it still answers facet calls until passivated.
ALLOWED: dict[Transition, tuple[frozenset[State], State]] = {
    Transition.CONFIGURE: (frozenset({State.CREATED}), State.CONFIGURED),
    Transition.ACTIVATE: (frozenset({State.CONFIGURED, State.PASSIVE}), State.ACTIVE),
    Transition.PASSIVATE: (frozenset({State.ACTIVE, State.FINISHED}), State.PASSIVE),
    Transition.REMOVE: (
        frozenset({State.CREATED, State.CONFIGURED, State.PASSIVE, State.ERROR}),
        State.REMOVED,
    ),
}

LIVE_STATES = frozenset({State.ACTIVE, State.FINISHED})


def target_of(state: State, transition: Transition) -> State:
    """The state a transition leads to, or LifecycleError naming what is allowed instead."""
    sources, target = ALLOWED[transition]
    if state not in sources:
        allowed = sorted(t.value for t, (src, _) in ALLOWED.items() if state in src)
        raise LifecycleError(
            f"cannot {transition.value} from state '{state.value}'"
            f" (allowed from here: {', '.join(allowed) or 'none'})"
        )
    return target
