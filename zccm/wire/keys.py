"""The Zenoh key scheme: the one place that knows how names become keys and keys become names.

Every other module builds and reads keys through these functions; none joins or splits a key
itself. Chunks that start with ``@`` (liveliness, admin, clock, containers) are never matched
by Zenoh's ``*`` or ``**``, which is what keeps the control plane apart from the data.
"""

from __future__ import annotations

import re

ROOT = "zccm"
# A name is one chunk of many keys (liveliness tokens hold four of them), and Zenoh carries
# a key in every declaration: 64 characters keep the longest well inside what it handles.
MAX_NAME = 64
NAME_PATTERN = re.compile(rf"^[A-Za-z_][A-Za-z0-9_-]{{0,{MAX_NAME - 1}}}$")
NAME_RULE = f"letters, digits, '_' and '-', not starting with a digit or '-', at most {MAX_NAME}"


def is_valid_name(name: str) -> bool:
    """Names become key chunks, so Zenoh's special characters are refused."""
    return bool(NAME_PATTERN.match(name))


def is_concrete(key: str) -> bool:
    """A key with no wildcard: what a control request must name before it acts. A ``*``
    stands only in a wildcard (``*``, ``**``, ``$*``): a key cannot hold one otherwise."""
    return "*" not in key


# -- data and operations -----------------------------------------------------------------
def data(deployment: str, instance: str, port: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/{port}"


def outputs(deployment: str, instance: str) -> str:
    """Every data key of one instance (its ports), for a replay that stands in for it."""
    return f"{ROOT}/{deployment}/{instance}/*"


def deployment_data(deployment: str = "*") -> str:
    """Every data and operation key of a deployment (no ``@`` chunk)."""
    return f"{ROOT}/{deployment}/**"


def operation(deployment: str, instance: str, facet: str, op: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/{facet}/{op}"


def split_data_key(key: str) -> tuple[str, str, str] | None:
    """Return (deployment, instance, port) for a data key, None for anything else."""
    parts = key.split("/")
    if len(parts) != 4 or parts[0] != ROOT or any(p.startswith("@") for p in parts[1:]):
        return None
    return parts[1], parts[2], parts[3]


def within_deployment(key: str) -> str:
    """The part of a key after ``zccm/<deployment>/`` (``camera/image``), or the key itself."""
    parts = key.split("/", 2)
    return parts[2] if len(parts) == 3 and parts[0] == ROOT else key


def without_root(key: str) -> str:
    """A key without its leading ``zccm/`` (``DEPLOYMENT/INSTANCE/PORT``)."""
    return key.removeprefix(f"{ROOT}/")


def port_of(key: str) -> str:
    """The last segment of a data key: its port."""
    return key.rpartition("/")[2]


MAX_KEY = 1024  # characters: the longest key zccm puts, declares or subscribes to


def is_carried(key: str) -> bool:
    """Short enough for every declaration Zenoh makes of it (names are at most MAX_NAME)."""
    return len(key) <= MAX_KEY


def is_key_expression(target: str) -> bool:
    """A command-line target that is a key (``zccm/demo/camera/image``), not ``I.PORT``."""
    return "/" in target and "." not in target.rsplit("/", 1)[-1]


# Globs (fnmatch, where * spans chunks) over whole keys, for recording and replay selections.
ADMIN_GLOB = "*/@admin/*"
CLOCK_GLOB = "*/@clock"


# -- liveliness --------------------------------------------------------------------------
def alive(deployment: str, node: str, instance: str) -> str:
    return f"{ROOT}/{deployment}/@alive/{node}/{instance}"


def alive_pattern(deployment: str = "*") -> str:
    return f"{ROOT}/{deployment}/@alive/*/*"


def parse_alive(key: str) -> tuple[str, str, str]:
    """Return (deployment, node, instance) of a liveliness key."""
    _, deployment, _, node, instance = key.split("/")
    return deployment, node, instance


def is_liveliness(key: str) -> bool:
    parts = key.split("/")
    return len(parts) > 2 and parts[0] == ROOT and "@alive" in parts[1:3]


# -- the admin facet of an instance ------------------------------------------------------
def admin(deployment: str, instance: str, op: str) -> str:
    return f"{ROOT}/{deployment}/{instance}/@admin/{op}"


def admin_op(key: str) -> tuple[str, str]:
    """Return (instance, operation) of an admin key."""
    parts = key.split("/")
    return parts[2], parts[-1]


def admin_events(deployment: str, instance: str = "*", event: str = "*") -> str:
    """Admin topics an instance publishes on (state changes, progress, finish)."""
    return f"{ROOT}/{deployment}/{instance}/@admin/event/{event}"


# -- node managers and containers --------------------------------------------------------
def node_manager(node: str, op: str) -> str:
    return f"{ROOT}/@node/{node}/{op}"


def node_alive(node: str) -> str:
    return f"{ROOT}/@node/{node}/@alive"


def node_of_manager(key: str) -> str:
    """The node whose manager a ``node_manager`` or ``node_alive`` key belongs to."""
    return key.split("/")[2]


def launch_claim(deployment: str, node: str, claim: str) -> str:
    """The liveliness token of a launcher for one node of a deployment it brings up."""
    return f"{ROOT}/{deployment}/@launch/{node}/{claim}"


def launch_claims(deployment: str) -> str:
    return f"{ROOT}/{deployment}/@launch/*/*"


def parse_launch_claim(key: str) -> tuple[str, str]:
    """Return (node, claim) of a launch claim."""
    parts = key.split("/")
    return parts[3], parts[4]


def container_control(deployment: str, node: str, op: str) -> str:
    return f"{ROOT}/{deployment}/@container/{node}/{op}"


def container_alive(deployment: str, node: str = "*", handle: str = "*") -> str:
    """The liveliness token of one container (``handle``: its process id on its host)."""
    return f"{ROOT}/{deployment}/@container/{node}/@alive/{handle}"


def parse_container_alive(key: str) -> tuple[str, str]:
    """Return (node, handle) of a container's liveliness key."""
    parts = key.split("/")
    return parts[3], parts[5]


# -- the deployment clock ----------------------------------------------------------------
def clock(deployment: str) -> str:
    return f"{ROOT}/{deployment}/@clock"


def deployment_of(key: str) -> str:
    """The deployment a key of ``zccm/<deployment>/...`` belongs to."""
    return key.split("/")[1]


def replay_control(player: str = "*", op: str = "*") -> str:
    """Where a running `zccm replay` answers pause, resume, toggle, step and status."""
    return f"{ROOT}/@replay/{player}/{op}"


def log(deployment: str) -> str:
    """Where recordings and the live view gather every instance's log records, for the one
    topic a Foxglove Log panel shows."""
    return f"{ROOT}/{deployment}/@log"


def plan_graph(deployment: str) -> str:
    """Where the live view serves a launched plan's component graph."""
    return f"{ROOT}/{deployment}/@plan"


def clock_control(deployment: str) -> str:
    return f"{ROOT}/{deployment}/@clock/control"


def clock_reached(deployment: str, follower: str = "**") -> str:
    """Where a container says how far its instances have worked through the ticks."""
    return f"{ROOT}/{deployment}/@clock/reached/{follower}"


def follower_of(key: str) -> str:
    """The follower name in a ``clock_reached`` key."""
    return key.split("/", 4)[4]
