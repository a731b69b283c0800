"""A recording's messages as text: `zccm mcap cat`, one JSON line per message, for reading a
run with grep, jq and less rather than a viewer. zccm's JSON channels print as written; a
ROS 2 export's CDR messages are decoded with their ros2msg definitions, so the exported file
reads back the same way."""

from __future__ import annotations

import base64
import json
from collections.abc import Callable, Iterator
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from mcap.records import Schema
from mcap_ros2.decoder import DecoderFactory

from zccm.data.mcapfile import Records, messages, utc
from zccm.data.recording import selected


def cat(path: Path, *, topics: list[str] | None = None, exclude: list[str] | None = None,
        start: float | None = None, end: float | None = None) -> Iterator[dict[str, Any]]:
    """Each selected message of the file in order, as {topic, log_time, schema, data};
    ``start``, ``end``: seconds into the recording, as replay's. What does not decode is
    printed as its bytes (base64) with the reason, never skipped unsaid."""
    records = Records(path)
    ros2 = DecoderFactory()
    decoders: dict[int, Callable[[bytes], Any] | None] = {}
    first: int | None = None
    for schema, channel, record in messages(records):
        first = record.log_time if first is None else first
        offset = (record.log_time - first) / 1e9
        if start is not None and offset < start:
            continue
        if end is not None and offset > end:
            break
        if not selected(channel.topic, topics or [], exclude or []):
            continue
        row: dict[str, Any] = {"topic": channel.topic, "log_time": utc(record.log_time),
                               "offset_s": round(offset, 9),
                               "schema": schema.name if schema else ""}
        row["data"] = _data(channel.message_encoding, schema, record.data, channel.id,
                            decoders, ros2)
        yield row
    if records.problem:
        yield {"problem": f"the file {records.problem}; printed what precedes"}


def _data(encoding: str, schema: Schema | None, data: bytes, channel: int,
          decoders: dict[int, Callable[[bytes], Any] | None], ros2: DecoderFactory) -> Any:
    if encoding == "json":
        try:
            return json.loads(data)
        except ValueError as exc:
            return {"undecoded": base64.b64encode(data).decode(), "reason": f"not JSON: {exc}"}
    if channel not in decoders:
        try:
            decoders[channel] = ros2.decoder_for(encoding, schema)
        except Exception:  # a definition the ros2msg parser does not take
            decoders[channel] = None
    decoder = decoders[channel]
    if decoder is None:
        return {"undecoded": base64.b64encode(data).decode(),
                "reason": f"message encoding {encoding!r} is not one zccm reads"}
    try:
        return plain(decoder(data))
    except Exception as exc:  # a damaged message: said, and the rest goes on
        return {"undecoded": base64.b64encode(data).decode(),
                "reason": f"does not decode as {schema.name if schema else encoding}: {exc}"}


def plain(value: Any) -> Any:
    """A decoded ROS 2 message as JSON values: its fields in order, bytes as base64."""
    if isinstance(value, SimpleNamespace) or hasattr(value, "__slots__"):
        names = getattr(value, "__slots__", None) or vars(value)
        return {name: plain(getattr(value, name)) for name in names}
    if isinstance(value, bytes | bytearray | memoryview):
        return base64.b64encode(bytes(value)).decode()
    if isinstance(value, list | tuple):
        return [plain(item) for item in value]
    if hasattr(value, "tolist"):  # a numpy array
        return value.tolist()
    return value
