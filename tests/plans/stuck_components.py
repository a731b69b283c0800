"""A component module that hangs when a container imports it (never when the launcher
checks the plan): a container stuck before it comes up."""

from __future__ import annotations

import sys
import time

from zccm.model.component import Component

if sys.argv[1:2] == ["container"]:
    time.sleep(600)


class Idle(Component):
    """Does nothing: only its import matters."""
