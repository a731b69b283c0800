"""Where logical nodes run, and how a process of the domain opens its Zenoh session.

Without a domain file every node runs on this machine (the embedded default): Zenoh in peer
mode on loopback, multicast scouting off, no router. The first zccm process listens on the
well-known loopback port (7447, or ``$ZCCM_PORT``); every later one connects to it and
listens on a port of its own, and Zenoh's gossip lets the peers find each other directly.
"""

from __future__ import annotations

import ipaddress
import json
import os
import re
import socket
import time
from pathlib import Path
from typing import Annotated, Any, Literal

import zenoh
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError

from zccm.deploy.loopback import SocketOwners, sessions_on
from zccm.deploy.yamlsrc import KeyPath, Located
from zccm.deploy.yamlsrc import load as load_yaml
from zccm.errors import PlanError, ZccmError, clipped, reason_of, zenoh_reason

DEFAULT_PORT = 7447
OPERATOR = "operator"  # the identity of launchers and CLI tools
ROUTER = "router"  # the identity of `zccm router`
TLS_KEYS = (
    "root_ca_certificate",
    "listen_certificate",
    "listen_private_key",
    "connect_certificate",
    "connect_private_key",
)

NETWORK_PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws")
SECURED_PROTOCOLS = ("tls", "quic")  # Zenoh's TLS settings apply to these links only
INSECURE_POWERS = ("may drive the robots (any instance's input), change settings (`zccm config "
                   "set`), call every facet, start and stop containers through the node managers"
                   " and read everything")
HOSTNAME = re.compile(r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?"
                      r"(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$")


def checked_endpoint(text: str) -> str:
    """A Zenoh endpoint ``proto/host:port`` (or ``unixsock-stream/PATH``), checked here so a
    wrong one is a plan error with its line, not Zenoh's message at launch."""
    proto, slash, rest = text.partition("/")
    address = _address(rest)
    if not slash or not address:
        raise ValueError(f"'{text}': expected PROTOCOL/HOST:PORT, e.g. tcp/192.0.2.7:7447")
    if proto == "unixsock-stream":
        return text
    if proto not in NETWORK_PROTOCOLS:
        raise ValueError(f"'{text}': unknown protocol '{proto}' (use one of "
                         f"{', '.join((*NETWORK_PROTOCOLS, 'unixsock-stream'))})")
    host, colon, port = address.rpartition(":")
    if not colon or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"'{text}': '{address}' needs a port from 0 to 65535 (HOST:PORT)")
    bare = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    try:
        ipaddress.ip_address(bare)
    except ValueError:
        if bare != host or not HOSTNAME.match(host):
            raise ValueError(f"'{text}': '{host}' is neither an IP address nor a host name"
                             ) from None
    return text


def endpoint_host(endpoint: str) -> str:
    """The host part of a checked ``proto/host:port`` endpoint."""
    return _address(endpoint.partition("/")[2]).rpartition(":")[0]


def _local(endpoint: str) -> bool:
    """Whether only this machine reaches ``endpoint``: a Unix socket, or a loopback address."""
    if endpoint.startswith("unixsock-stream/"):
        return True
    host = endpoint_host(endpoint)
    bare = host[1:-1] if host.startswith("[") else host
    if bare == "localhost":
        return True
    try:
        return ipaddress.ip_address(bare).is_loopback
    except ValueError:
        return False


def _bindable(host: str) -> bool:
    bare = host[1:-1] if host.startswith("[") else host
    try:
        family = socket.AF_INET6 if ":" in bare else socket.AF_INET
        with socket.socket(family, socket.SOCK_STREAM) as probe:
            probe.bind((bare, 0))
        return True
    except OSError:  # not an address of this machine, or a name that does not resolve here
        return False


def _address(rest: str) -> str:
    return re.split(r"[?#]", rest, maxsplit=1)[0]


Endpoint = Annotated[str, AfterValidator(checked_endpoint)]


class NodeEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")
    listen: list[Endpoint] = Field(default_factory=list)
    connect: list[Endpoint] = Field(default_factory=list)


class TlsEntry(BaseModel):
    model_config = ConfigDict(extra="forbid")
    root_ca_certificate: str | None = None
    listen_certificate: str | None = None
    listen_private_key: str | None = None
    connect_certificate: str | None = None
    connect_private_key: str | None = None
    enable_mtls: bool = False
    # a folder of IDENTITY.pem and IDENTITY.key: each process takes its own (a node's name,
    # or "operator" for launch and the CLI tools), so one domain file serves every host
    certificates: str | None = None


class UsrPwdEntry(BaseModel):
    """Zenoh's user/password authentication, for a domain without TLS."""

    model_config = ConfigDict(extra="forbid")
    user: str
    password: str
    dictionary_file: str | None = None  # user:password lines this process accepts


class Domain(BaseModel):
    model_config = ConfigDict(extra="forbid")
    mode: Literal["peer", "client"] = "peer"
    router: list[Endpoint] = Field(default_factory=list)
    nodes: dict[str, NodeEntry] = Field(default_factory=dict)
    tls: TlsEntry | None = None
    # Zenoh's session lease: a host silent this long is gone (its liveliness tokens with it);
    # a shorter outage is not seen at all. Zenoh's own default.
    lease: float = Field(10.0, ge=1.0, le=3600.0)
    usrpwd: UsrPwdEntry | None = None
    # Zenoh's own access_control section, as `zccm certs` derives it from a plan
    access_control: dict[str, Any] | None = None
    # frames between the processes of one host go through shared memory (zccm/runtime/shm.py)
    shared_memory: bool = True
    # pushes in a burst travel as batches (zccm/runtime/batching.py): false for readers that take
    # one message per sample and cannot split them
    batching: bool = True
    # a domain on the network without mutual TLS, accepted knowingly (a warning at each start)
    insecure: bool = False
    # s the nodes keep a run once its launcher is gone (None: three leases)
    operator_grace: float | None = Field(None, ge=0.0, le=86400.0)
    embedded: bool = True

    @property
    def patience(self) -> float:
        """How long the clock waits for a follower that is alive but does not move."""
        return self.lease + 2.0

    @property
    def stuck_after(self) -> float:
        """How long a process that shows no progress (no new link, no phase, no CPU time)
        is waited for: the lease, but never so short that a loaded machine's pause passes
        for a stuck process."""
        return max(self.lease, 10.0)

    @property
    def orphan_grace(self) -> float:
        """How long a node manager keeps a launch's containers once their launcher is gone
        (so a launcher cut off for a while can still take them back): ``operator_grace``,
        or three leases, since a dead link can take up to a lease more to be noticed."""
        return 3 * self.lease if self.operator_grace is None else self.operator_grace

    def exposed(self) -> list[tuple[KeyPath, str]]:
        """The endpoints that other hosts reach without a certificate of the domain's
        authority: not loopback, and not ``tls/`` or ``quic/`` under mutual TLS."""
        if self.embedded:
            return []
        places: list[tuple[KeyPath, str]] = [
            (("nodes", node, kind, i), endpoint) for node, entry in self.nodes.items()
            for kind in ("listen", "connect")
            for i, endpoint in enumerate(getattr(entry, kind))]
        places += [(("router", i), endpoint) for i, endpoint in enumerate(self.router)]
        return [(path, endpoint) for path, endpoint in places if self.unsecured(endpoint)]

    def unsecured(self, endpoint: str) -> bool:
        """Whether other hosts reach ``endpoint`` without a certificate."""
        mtls = self.tls is not None and self.tls.enable_mtls and bool(
            self.tls.certificates or self.tls.root_ca_certificate)
        return not _local(endpoint) and not (
            mtls and endpoint.split("/", 1)[0] in SECURED_PROTOCOLS)

    def warnings(self) -> list[str]:
        """What to say at each start of a domain accepted as ``insecure``."""
        exposed = self.exposed()
        if not self.insecure or not exposed:
            return []
        endpoints = list(dict.fromkeys(endpoint for _, endpoint in exposed))
        shown = ", ".join(endpoints[:3])
        more = f" and {len(endpoints) - 3} more" if len(endpoints) > 3 else ""
        return [f"this domain is insecure (insecure: true): any host that reaches {shown}{more}"
                f" {INSECURE_POWERS}"]

    def endpoints_for(self, node: str | None) -> tuple[list[str], list[str]]:
        """(listen, connect) endpoints of a process hosting ``node`` (None: a domain tool)."""
        if self.embedded:
            return [f"tcp/127.0.0.1:{embedded_port()}"], []
        entry = self.nodes.get(node) if node else None
        if entry is None:
            return [], [ep for n in self.nodes.values() for ep in n.listen] + list(self.router)
        listen = [] if self.mode == "client" else list(entry.listen)
        return listen, list(entry.connect) + list(self.router)

    def is_here(self, node: str) -> bool:
        """Whether ``node`` can run on this machine: it listens on an address of this
        machine, or on none (a client, or a node the domain does not place)."""
        entry = self.nodes.get(node)
        return entry is None or not entry.listen or self.listens_here(node)

    def listens_here(self, node: str) -> bool:
        """Whether ``node`` surely runs on this machine (shared memory can reach it): the
        domain is embedded, or the node listens on an address of this machine. A node that
        listens nowhere could be anywhere."""
        if self.embedded:
            return True
        entry = self.nodes.get(node)
        return entry is not None and any(
            ep.startswith("unixsock-stream/") or _bindable(endpoint_host(ep))
            for ep in entry.listen)

    def settings(self, identity: str = OPERATOR) -> dict[str, Any]:
        settings: dict[str, Any] = {"mode": self.mode, "scouting/multicast/enabled": False,
                                    "transport/link/tx/lease": round(self.lease * 1000),
                                    # a blocked sender closes its link after this: not before
                                    # the lease, or an outage Zenoh would ride out ends it
                                    "transport/link/tx/queue/congestion_control/block/"
                                    "wait_before_close": round(self.lease * 1e6)}
        if not self.shared_memory:
            settings["transport/shared_memory/enabled"] = False
        if self.tls is not None:
            for name in TLS_KEYS:
                value = getattr(self.tls, name)
                if value:
                    settings[f"transport/link/tls/{name}"] = value
            if self.tls.certificates:
                for name, path in identity_files(self.tls.certificates, identity).items():
                    settings[f"transport/link/tls/{name}"] = path
            settings["transport/link/tls/enable_mtls"] = self.tls.enable_mtls
        if self.usrpwd is not None:
            settings["transport/auth/usrpwd"] = self.usrpwd.model_dump(exclude_none=True)
        if self.access_control is not None:
            settings["access_control"] = self.access_control
        return settings


def identity(node: str | None) -> str:
    """Who a process is to the domain: its node, or the operator (``$ZCCM_IDENTITY``)."""
    return node or os.environ.get("ZCCM_IDENTITY", OPERATOR)


def identity_files(folder: str, name: str) -> dict[str, str]:
    certificate, key = Path(folder) / f"{name}.pem", Path(folder) / f"{name}.key"
    if not (certificate.exists() and key.exists()):
        raise ZccmError(f"no certificate for '{name}' in {folder} (expected {certificate.name}"
                        f" and {key.name}; `zccm certs` makes them)")
    return {"listen_certificate": str(certificate), "listen_private_key": str(key),
            "connect_certificate": str(certificate), "connect_private_key": str(key)}


def embedded_port() -> int:
    """The embedded domain's port: ``$ZCCM_PORT`` if set, a TCP port from 1 to 65535."""
    text = os.environ.get("ZCCM_PORT", str(DEFAULT_PORT))
    if not text.isdigit() or not 1 <= int(text) <= 65535:
        raise ZccmError(f"ZCCM_PORT={clipped(text, 20)}: a TCP port is a whole number from 1"
                        " to 65535")
    return int(text)


def load_domain(path: Path | str | None, *, plain: bool = False) -> Domain:
    """The domain of ``path`` (None: the embedded one). One on the network needs mutual
    TLS or ``insecure: true``; ``plain`` takes it as it is (`zccm certs` secures it)."""
    if path is None:
        return Domain()
    located = load_yaml(path)
    try:
        domain = Domain.model_validate(located.data or {})
    except ValidationError as exc:
        raise PlanError([_problem(located, err) for err in exc.errors()]) from None
    base = Path(path).parent
    problems = []
    if domain.tls is not None:
        for name in (*TLS_KEYS, "certificates"):
            value = getattr(domain.tls, name)
            if value and not (base / value).exists():
                problems.append(located.problem(("tls", name), f"file not found: {value}"))
            elif value:
                setattr(domain.tls, name, str((base / value).resolve()))
    if domain.usrpwd is not None and domain.usrpwd.dictionary_file:
        value = domain.usrpwd.dictionary_file
        if not (base / value).exists():
            problems.append(located.problem(("usrpwd", "dictionary_file"),
                                            f"file not found: {value}"))
        else:
            domain.usrpwd.dictionary_file = str((base / value).resolve())
    if domain.mode == "client" and not domain.router:
        problems.append(located.problem(("mode",), "client mode needs a 'router' endpoint"))
    if problems:
        raise PlanError(problems)
    # a file that places no node and names no router keeps the embedded loopback domain
    # and only changes its settings (``shared_memory: false``, ``lease``)
    domain = domain.model_copy(update={"embedded": not (domain.nodes or domain.router)})
    if not (plain or domain.insecure):
        exposed = domain.exposed()
        if exposed:
            raise PlanError([located.problem(place, f"{endpoint}: a link over the network "
                                                    "without mutual TLS") for place, endpoint
                             in exposed] + [
                f"{path}: without certificates any host of the network {INSECURE_POWERS}. "
                f"`zccm certs PLAN --domain {path} --out DIR` makes DIR/domain.yaml, the same "
                "domain over mutual TLS with the plan as its access rules; or say "
                "`insecure: true` in the domain file to accept it (a trusted, closed network)"])
    return domain


def _problem(located: Located, err: Any) -> str:
    return located.problem(tuple(err["loc"]), reason_of(err))


def config_of(settings: dict[str, Any]) -> zenoh.Config:
    config = zenoh.Config()
    for key, value in settings.items():
        config.insert_json5(key, json.dumps(value))
    return config


def open_session(domain: Domain, *, node: str | None = None,
                 hub: bool = True) -> zenoh.Session:
    """Open this process's one Zenoh session in the domain.

    The first process of a node takes the node's listen endpoints; later ones (more
    containers, tools) find them taken, listen on a free port of the same address instead
    and connect to the first one. ``hub=False`` (a short-lived tool) never takes the
    embedded domain's port: the processes that joined through a tool that then ended
    would be left without the port they all connect to, and a tool alone has nothing to
    see anyway.
    """
    listen, connect = domain.endpoints_for(node)
    base = domain.settings(identity(node))
    who = f"node {node}" if node else "this tool"
    joining = False  # a process of this machine holds the endpoint: it answers at once
    if domain.embedded and not hub:
        joining = _accepts(embedded_port())
        connect, listen = listen, [_any_port(ep) for ep in listen]
    elif listen:
        try:
            return zenoh.open(config_of(base | {"listen/endpoints": listen,
                                              "connect/endpoints": connect}))
        except zenoh.ZError as exc:
            if "in use" not in str(exc):
                hint = (f" (the domain file places {who} on another machine)"
                        if node and not domain.is_here(node) else "")
                raise ZccmError(f"{who}: cannot listen on {', '.join(listen)}: "
                                f"{zenoh_reason(exc)}{hint}") from None
        connect = connect + listen
        listen = [_any_port(ep) for ep in listen]
        joining = True
    try:
        session = zenoh.open(config_of(base | {"listen/endpoints": listen,
                                             "connect/endpoints": connect}))
    except zenoh.ZError as exc:
        raise ZccmError(f"{who}: cannot open a Zenoh session (listen {listen or 'none'}, "
                        f"connect {connect or 'none'}): {zenoh_reason(exc)}") from None
    if joining:  # linked before the first question: one asked too early hears nobody
        deadline = time.monotonic() + domain.lease
        while not list(session.info.peers_zid()) and time.monotonic() < deadline:
            time.sleep(0.005)
    return session


def _accepts(port: int) -> bool:
    """Whether a process of this machine listens on the loopback ``port``."""
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1.0) as probe:
            return probe.getsockname() != probe.getpeername()  # not connected to itself
    except OSError:
        return False


def settle(session: zenoh.Session, *, timeout: float = 2.0, quiet: float = 0.2) -> None:
    """Wait until gossip stops adding peers: where nothing counts the domain's sessions
    (peers placed on several hosts), the best a tool can do before it asks."""
    deadline = time.monotonic() + timeout
    count, stable_since = -1, time.monotonic()
    while time.monotonic() < deadline:
        now_count = len(list(session.info.peers_zid()))
        if now_count != count:
            count, stable_since = now_count, time.monotonic()
        elif count > 0 and time.monotonic() - stable_since >= quiet:
            return
        time.sleep(0.03)


def join(session: zenoh.Session, domain: Domain) -> int:
    """Wait until this session is linked to every session of the domain it can know of, so
    that a question asked next reaches them all; returns how many it gave up on (0: all).

    Peers do not route for each other: a tool that asks before it is linked to a container
    does not hear that container's answers. On this machine's embedded domain the kernel
    counts the sessions (zccm/deploy/loopback.py): the wait lasts while linking goes on, and
    gives up on the rest only after ``stuck_after`` with no new link (a stopped or hung
    process).
    A client is joined once its router answers. Peers placed on several hosts are counted
    by nobody: there gossip is given time to settle.
    """
    if domain.mode == "client":
        deadline = time.monotonic() + domain.lease
        while not list(session.info.routers_zid()) and time.monotonic() < deadline:
            time.sleep(0.01)
        return 0 if list(session.info.routers_zid()) else 1
    if not domain.embedded:
        settle(session)
        return 0
    best, progress_at = -1, time.monotonic()
    owners = SocketOwners()
    while True:
        expected = sessions_on(embedded_port(), owners=owners)
        linked = len(list(session.info.peers_zid()))
        if expected is None:  # no socket table here
            settle(session)
            return 0
        if linked >= expected:
            return 0
        if linked > best:
            best, progress_at = linked, time.monotonic()
        elif time.monotonic() - progress_at > domain.stuck_after:
            return expected - linked
        time.sleep(0.01)


def unlinked(missing: int, lease: float) -> str:
    """What a tool says when ``join`` gave up on some sessions."""
    return (f"{missing} session(s) of the domain did not link within {lease:g} s:"
            " stopped or hung processes? What they hold is not seen from here")


def _any_port(endpoint: str) -> str:
    head, _, _ = endpoint.rpartition(":")
    return f"{head}:0"
