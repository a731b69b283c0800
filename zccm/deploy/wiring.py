"""One instance's wiring, and one node's part of a plan: what the runtime is given.

A container, an instance's bindings and its admin servant never see the whole plan: the
launcher sends each container its ``NodePart``, made from the checked plan by
``Plan.part``, and each instance gets its ``Wiring``, which says for every port what is at
the other end and on which node. Both are plain pydantic models, so they cross to a
container as part of its assignment and are checked there by their schema alone.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from zccm.deploy.entries import ClockEntry, LinkEffects


class Link(BaseModel):
    """The far end of a connection: an instance's port, and the node that instance runs on;
    for a sink's source, what the connection does to its messages."""

    model_config = ConfigDict(frozen=True)
    instance: str
    port: str
    node: str
    effects: LinkEffects | None = None

    def __str__(self) -> str:
        return f"{self.instance}.{self.port}"


class Wiring(BaseModel):
    """An instance of the plan: its type and checked attributes, and the links of its ports."""

    model_config = ConfigDict(frozen=True)
    deployment: str
    instance: str
    node: str
    type: str  # as the plan names it: a registered name or module:Class
    attributes: dict[str, Any] = Field(default_factory=dict)
    sinks: dict[str, list[Link]] = Field(default_factory=dict)  # per source port
    sources: dict[str, list[Link]] = Field(default_factory=dict)  # per sink port
    providers: dict[str, Link] = Field(default_factory=dict)  # per bound receptacle
    facets: list[str] = Field(default_factory=list)

    def sinks_of(self, port: str) -> list[Link]:
        return self.sinks.get(port, [])

    def sources_of(self, port: str) -> list[Link]:
        return self.sources.get(port, [])


class NodePart(BaseModel):
    """What the container of one node hosts: its instances in start order, and the little
    of the rest of the plan it needs (the deployment clock, the names of the other nodes)."""

    model_config = ConfigDict(frozen=True)
    deployment: str
    node: str
    nodes: list[str]
    clock: ClockEntry | None = None
    clock_node: str | None = None  # the node of the clock source's instance
    absent: list[str] = Field(default_factory=list)  # instances a replay stands in for
    instances: list[Wiring]

    def wiring(self, instance: str) -> Wiring:
        return next(w for w in self.instances if w.instance == instance)
