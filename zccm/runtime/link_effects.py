"""What a connection does to its messages on their way into a sink (the plan's ``drop``,
``offset``, ``quantize``, ``delay`` and ``sample``, zccm/deploy/entries.py), kept here so
that no component has to fake its communication: the seed's sampled, quantized, lossy and
late links are a property of the plan.

Each connection of a sink gets its own ``Channel``, in this order: dropped (a seeded
generator per connection, so a run is repeated exactly), offset, quantized, then held
``delay`` seconds and, with ``sample``, given to the handler only at multiples of the period
(the newest message of each period). Times are the instance's clock, simulated under a
plan's clock; a message held is delivered by a clock callback, as a timer fires.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Callable
from typing import Any

import numpy as np

from zccm.deploy.entries import LinkEffects
from zccm.model.message import Message, number_fields
from zccm.runtime.counters import Counters

Later = Callable[[float, Callable[[], None]], None]  # run fn at that time of the clock
# a clock's time is a sum of steps, which drifts from the exact instant by float rounding:
# what is due at an instant is asked for this much before it, so its own tick runs it
EARLY = 1e-9


def rounded(value: Any, step: float) -> Any:
    if isinstance(value, bool):
        return value
    if isinstance(value, int | float):
        return round(value / step) * step if math.isfinite(value) else value
    if isinstance(value, list | tuple):
        return type(value)(rounded(item, step) for item in value)
    return value


class Channel:
    """One connection into a sink, with its effects; ``take`` is given each message."""

    def __init__(self, effects: LinkEffects, cls: type[Message], source: str,
                 now: Callable[[], float], later: Later, counters: Counters) -> None:
        self.effects, self.now, self.later, self.counters = effects, now, later, counters
        # a generator per connection: the same plan drops the same messages
        self.rng = np.random.default_rng([effects.seed, zlib.crc32(source.encode())])
        quantize = effects.quantize
        self.fields = (quantize.fields or number_fields(cls, floats_only=True)) \
            if quantize is not None else []
        self._newest: tuple[Message, Callable[[Message], None]] | None = None
        self._sampler_due = False

    def take(self, message: Message, handler: Callable[[Message], None]) -> None:
        effects = self.effects
        if effects.drop and self.rng.random() < effects.drop:
            self.counters.link_dropped += 1
            return
        if effects.offset or self.fields:
            message = self._shaped(message)
        if effects.delay:
            self.later(self.now() + effects.delay - EARLY,
                       lambda: self._arrive(message, handler))
        else:
            self._arrive(message, handler)

    def _shaped(self, message: Message) -> Message:
        effects, changes = self.effects, {}
        for name, value in effects.offset.items():
            current = getattr(message, name)
            changes[name] = type(current)(v + value for v in current) \
                if isinstance(current, list | tuple) else current + value
        if effects.quantize is not None:
            for name in self.fields:
                changes[name] = rounded(changes.get(name, getattr(message, name)),
                                        effects.quantize.step)
        return message.model_copy(update=changes)

    def _arrive(self, message: Message, handler: Callable[[Message], None]) -> None:
        period = self.effects.sample
        if period is None:
            handler(message)
            return
        self._newest = (message, handler)
        if not self._sampler_due:
            now = self.now()
            instant = math.ceil(now / period - 1e-6) * period
            if instant <= now + EARLY:  # on a sampling instant: this one goes now
                self._sample()
                return
            self._sampler_due = True
            self.later(instant - EARLY, self._sample)

    def _sample(self) -> None:
        self._sampler_due = False
        if self._newest is not None:
            message, handler = self._newest
            self._newest = None
            handler(message)
