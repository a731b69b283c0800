"""The batch's wire form: several messages of one port in one Zenoh sample.

zccm/runtime/batching.py decides when pushes travel together. A batch's encoding is
``zccm/batch;<the message's own encoding>``, its payload the records one after another,
each ``<u32 attachment length><u32 payload length>`` then the message's attachment (its
envelope and header) and its payload. Every reader of data keys in zccm (sinks, recording,
the live view, ``echo``, ``hz``) splits a batch back into the messages it holds with
``unbatched`` (``messages_of`` a sample); a domain's ``batching: false`` turns batches off
for readers that cannot.
"""

from __future__ import annotations

import struct
from typing import TYPE_CHECKING

from zccm.errors import DecodeError

if TYPE_CHECKING:
    import zenoh

BATCH_ENCODING = "zccm/batch"
RECORD = struct.Struct("<II")  # attachment length, payload length
RECORD_SIZE = RECORD.size


def batch_encoding(encoding: str) -> str:
    return f"{BATCH_ENCODING};{encoding}"


def inner_encoding(encoding: str) -> str | None:
    """The messages' own encoding if ``encoding`` is a batch's, else None."""
    base, _, inner = encoding.partition(";")
    return inner if base == BATCH_ENCODING else None


def pack_batch(records: list[tuple[bytes, bytes]]) -> bytes:
    parts: list[bytes] = []
    for attachment, payload in records:
        parts += (RECORD.pack(len(attachment), len(payload)), attachment, payload)
    return b"".join(parts)


def unpack_batch(raw: bytes) -> list[tuple[bytes, bytes]]:
    """The (attachment, payload) of each message; DecodeError names where it is cut."""
    records: list[tuple[bytes, bytes]] = []
    offset, end, head = 0, len(raw), RECORD_SIZE
    while offset < end:
        if end - offset < head:
            raise DecodeError(f"batch cut inside the record header at byte {offset}")
        attachment_size, payload_size = RECORD.unpack_from(raw, offset)
        start = offset + head
        middle = start + attachment_size
        offset = middle + payload_size
        if offset > end:
            raise DecodeError(f"batch record {len(records) + 1} runs {offset - end} bytes past"
                              f" the end ({end} bytes)")
        records.append((raw[start:middle], raw[middle:offset]))
    return records


def unbatched(encoding: str, payload: bytes,
              attachment: bytes | None) -> list[tuple[str, bytes, bytes | None]]:
    """The messages one sample holds, as (encoding, payload, attachment): itself, or those of
    a batch. DecodeError for a batch that does not split."""
    inner = inner_encoding(encoding)
    if inner is None:
        return [(encoding, payload, attachment)]
    return [(inner, body, head) for head, body in unpack_batch(payload)]


def messages_of(sample: zenoh.Sample) -> list[tuple[str, bytes, bytes | None]]:
    """``unbatched`` of a Zenoh sample, for the tools that read data keys."""
    attachment = sample.attachment
    return unbatched(str(sample.encoding), sample.payload.to_bytes(),
                     attachment.to_bytes() if attachment is not None else None)


def message_count(sample: zenoh.Sample) -> int:
    """How many messages a sample holds: one, or those of a batch (a cut one counts as one,
    as it came)."""
    if inner_encoding(str(sample.encoding)) is None:
        return 1
    try:
        return len(unpack_batch(sample.payload.to_bytes()))
    except DecodeError:
        return 1
