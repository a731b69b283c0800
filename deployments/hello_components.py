"""The smallest useful zccm system: a counter, a listener that checks it, a calculator service.

It lives beside `hello.yaml` (modules next to a plan are importable) and shows every port kind.
"""

from __future__ import annotations

import itertools

from zccm import Component, EventSink, EventSource, Facet, Interface, Message, Receptacle, periodic
from zccm.errors import CallError


class Count(Message):
    n: int


class Arithmetic(Interface):
    def add(self, a: float, b: float) -> float: ...


class Counter(Component):
    """Counts up at `rate` Hz."""

    class Attributes(Component.Attributes):
        rate: float = 20.0

    count = EventSource(Count)

    def configure(self) -> None:
        self.n = 0

    @periodic("rate")
    def tick(self) -> None:
        self.n += 1
        self.count.push(Count(n=self.n))


class Checker(Component):
    """Listens for `expect` counts, checks none was lost, asks the calculator for the sum."""

    class Attributes(Component.Attributes):
        expect: int = 100

    count = EventSink(Count)
    arithmetic = Receptacle(Arithmetic)
    finite = True

    def configure(self) -> None:
        self.seen: list[int] = []

    def on_count(self, message: Count) -> None:
        self.seen.append(message.n)
        self.progress(len(self.seen), self.attributes.expect, text="counting")
        if len(self.seen) == self.attributes.expect:
            try:
                total = self.arithmetic.add(float(sum(self.seen)), 0.0)
            except CallError as exc:
                total = f"{type(exc).__name__}: {exc}"
            gaps = sum(1 for a, b in itertools.pairwise(self.seen) if b != a + 1)
            self.finish({"received": len(self.seen), "gaps": gaps, "sum": total})


class Calculator(Component):
    arithmetic = Facet(Arithmetic)

    def add(self, a: float, b: float) -> float:
        return a + b
