"""The Zenoh key scheme: the one place that knows how names become keys."""

from __future__ import annotations

import re

ROOT = "zccm"
NAME_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_-]*$")


def is_valid_name(name: str) -> bool:
    """Names become key chunks, so Zenoh's special characters are refused."""
    return bool(NAME_PATTERN.match(name))


def data(deployment: str, instance: str, port: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/{port}"


def operation(deployment: str, instance: str, facet: str, op: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/{facet}/{op}"


def alive(deployment: str, node: str, instance: str) -> str:
    return f"{ROOT}/{deployment}/@alive/{node}/{instance}"


def alive_pattern(deployment: str = "*") -> str:
    return f"{ROOT}/{deployment}/@alive/*/*"


def parse_alive(key: str) -> tuple[str, str, str]:
    """Return (deployment, node, instance) of a liveliness key."""
    _, deployment, _, node, instance = key.split("/")
    return deployment, node, instance


def admin(deployment: str, instance: str, op: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/@admin/{op}"


def admin_events(deployment: str, instance: str = "*", event: str = "*") -> str:
    """Admin topics an instance publishes on (state changes, progress, finish)."""
    return f"{ROOT}/{deployment}/{instance}/@admin/event/{event}"


def node_manager(node: str, op: str) -> str:
    return f"{ROOT}/@node/{node}/{op}"


def node_alive(node: str) -> str:
    return f"{ROOT}/@node/{node}/@alive"


def clock(deployment: str) -> str:
    return f"{ROOT}/{deployment}/@clock"


def clock_control(deployment: str) -> str:
    return f"{ROOT}/{deployment}/@clock/control"


def clock_progress(deployment: str, follower: str = "**") -> str:
    """Where a container says how far its instances have worked through the ticks."""
    return f"{ROOT}/{deployment}/@clock/progress/{follower}"


def container_control(deployment: str, node: str, op: str) -> str:
    return f"{ROOT}/{deployment}/@container/{node}/{op}"


def split_data_key(key: str) -> tuple[str, str, str] | None:
    """Return (deployment, instance, port) for a data key, None for anything else."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT or any(p.startswith("@") for p in parts[1:]):
        return None
    return parts[1], parts[2], parts[3]
