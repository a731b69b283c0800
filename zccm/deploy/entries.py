"""What a plan file may hold, entry by entry: the schema its YAML is checked against."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, field_validator

RestartPolicy = Literal["never", "on-failure", "always"]
DEFAULT_NODE = "main"


class InstanceEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    type: str
    node: str = DEFAULT_NODE
    attributes: dict[str, Any] = Field(default_factory=dict)
    restart: RestartPolicy = "never"
    max_restarts: int = Field(3, ge=0)
    backoff: float = Field(0.5, ge=0)
    finite: bool | None = None
    # the run may go on without it: lost for good, it blocks no finite instance that takes
    # from it and fails no launch (said, and in launch.json); one robot of a fleet
    expendable: bool = False


MAX_TICKS_PER_SECOND = 20_000


class ClockEntry(BaseModel):
    """The deployment clock (zccm/runtime/lockstep.py). ``rate``: simulated seconds per wall second,
    or ``max`` (also null): as fast as the instances go. ``lead``: seconds of the window the
    clock may run ahead of the slowest instance (0.05, the default), 0 for the exact
    lockstep (the same run at any rate and load, about half as fast), or null for a
    free-running clock."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    source: str
    rate: float | None = Field(1.0, gt=0)
    step: float = Field(0.01, gt=0)
    lead: float | None = Field(0.05, ge=0)

    @field_validator("rate", mode="before")
    @classmethod
    def max_is_unpaced(cls, rate: Any) -> Any:
        return None if rate == "max" else rate

    @field_validator("lead")
    @classmethod
    def lead_spans_steps(cls, lead: float | None, info: ValidationInfo) -> float | None:
        step = info.data.get("step")
        if lead and step is not None and lead < 2 * step:
            raise ValueError(f"lead {lead:g} s must be 0 (exact), at least two steps"
                             f" ({2 * step:g} s), or null for a free-running clock")
        if lead is None and "rate" in info.data and info.data["rate"] is None:
            raise ValueError("a free-running clock (lead: null) needs a rate: at rate max"
                             " nothing would hold it back")
        return lead

    @field_validator("step")
    @classmethod
    def ticks_a_machine_can_send(cls, step: float, info: ValidationInfo) -> float:
        """rate / step ticks go out per wall second: a bound keeps a typo from flooding."""
        rate = info.data.get("rate")
        if rate is not None and rate / step > MAX_TICKS_PER_SECOND:
            raise ValueError(f"step {step:g} s at rate {rate:g} is {rate / step:.0f} ticks per"
                             f" wall second; at most {MAX_TICKS_PER_SECOND} (or rate: max)")
        return step


class Quantize(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    step: float = Field(gt=0)
    fields: list[str] | None = None  # default: every numeric field


class LinkEffects(BaseModel):
    """What a connection does to its messages (communication constraints, seed 004), in the
    sink's clock, simulated time under a plan's clock: dropped with probability ``drop``
    (seeded), ``offset`` added to fields, numbers rounded to ``quantize`` steps, held
    ``delay`` seconds, and delivered at most every ``sample`` seconds (the newest message at
    each sampling instant). A connection without them delivers as it comes; ``sample: 0``
    and ``quantize: 0`` are none, so that a plan variable can turn them off."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)
    drop: float = Field(0.0, ge=0, lt=1)
    seed: int = 0
    offset: dict[str, float] = Field(default_factory=dict)
    quantize: Quantize | None = None
    delay: float = Field(0.0, ge=0)
    sample: float | None = Field(None, gt=0)

    @field_validator("quantize", mode="before")
    @classmethod
    def step_alone(cls, value: Any) -> Any:
        if isinstance(value, int | float) and not isinstance(value, bool):
            return None if value == 0 else {"step": value}
        return value

    @field_validator("sample", mode="before")
    @classmethod
    def zero_is_none(cls, value: Any) -> Any:
        return None if value == 0 and not isinstance(value, bool) else value

    def describe(self) -> str:
        """As `zccm graph` labels the connection: empty for one that changes nothing."""
        parts = [f"sample {self.sample:g} s" if self.sample else "",
                 f"delay {self.delay:g} s" if self.delay else "",
                 f"drop {self.drop:g}" if self.drop else "",
                 f"quantize {self.quantize.step:g}" if self.quantize else "",
                 "offset " + ", ".join(f"{k} {v:+g}" for k, v in self.offset.items())
                 if self.offset else ""]
        return ", ".join(p for p in parts if p)


EFFECT_KEYS = set(LinkEffects.model_fields)


class PlanEntry(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
    name: str
    description: str = ""
    clock: ClockEntry | None = None
    instances: dict[str, InstanceEntry] = Field(min_length=1)
    connections: list[dict[str, Any]] = Field(default_factory=list)
