"""`zccm certs PLAN --domain F --out DIR`: a certificate authority and one identity per node of
the plan and one for the operator, and a domain file with mutual TLS on every link and the
plan's access rules (zccm/security/access.py).

Every certificate's common name is its identity (the node's name, or ``operator``), which is
what the access rules name; its subject alternative names are the addresses the domain file
gives that node, so a peer connecting to ``tls/10.0.0.7:7447`` can check it is talking to the
node it meant. Hand each host its own ``NAME.pem`` and ``NAME.key`` with ``ca.pem`` and the
domain file; keep ``ca.key`` off the network.
"""

from __future__ import annotations

import datetime
import ipaddress
from pathlib import Path
from typing import Any

import yaml
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from zccm.deploy.domain import OPERATOR, ROUTER, Domain, endpoint_host
from zccm.deploy.plan import Plan
from zccm.errors import UsageError
from zccm.files import check_output, read_bounded, write_file
from zccm.security.access import access_rules

PrivateKey = ec.EllipticCurvePrivateKey
PEM_BYTES = 1 << 16  # an authority's certificate or key file is a few hundred bytes


def _key() -> PrivateKey:
    return ec.generate_private_key(ec.SECP256R1())


def _write_key(path: Path, key: PrivateKey) -> None:
    write_file(path, key.private_bytes(serialization.Encoding.PEM,
                                       serialization.PrivateFormat.PKCS8,
                                       serialization.NoEncryption()), "--out", mode=0o600)


def _write_certificate(path: Path, certificate: x509.Certificate) -> None:
    write_file(path, certificate.public_bytes(serialization.Encoding.PEM), "--out")


def _names(hosts: set[str]) -> list[x509.GeneralName]:
    names: list[x509.GeneralName] = []
    for host in sorted(hosts):
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(host.strip("[]"))))
        except ValueError:
            names.append(x509.DNSName(host))
    return names


def _issue(name: str, hosts: set[str], ca_key: PrivateKey, ca: x509.Certificate | None,
           days: int) -> tuple[x509.Certificate, PrivateKey]:
    key = ca_key if ca is None else _key()
    subject = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])
    now = datetime.datetime.now(datetime.UTC)
    builder = (x509.CertificateBuilder()
               .subject_name(subject)
               .issuer_name(subject if ca is None else ca.subject)
               .public_key(key.public_key())
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - datetime.timedelta(minutes=5))
               .not_valid_after(now + datetime.timedelta(days=days)))
    if ca is None:
        builder = builder.add_extension(x509.BasicConstraints(ca=True, path_length=0),
                                        critical=True)
        builder = builder.add_extension(x509.KeyUsage(
            digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
            key_encipherment=False, data_encipherment=False, key_agreement=False,
            encipher_only=False, decipher_only=False), critical=True)
    else:
        builder = builder.add_extension(x509.BasicConstraints(ca=False, path_length=None),
                                        critical=True)
        builder = builder.add_extension(x509.ExtendedKeyUsage(
            [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
        builder = builder.add_extension(x509.SubjectAlternativeName(_names(hosts)),
                                        critical=False)
    return builder.sign(ca_key, hashes.SHA256()), key


def issue(folder: Path, name: str, *, hosts: set[str] | None = None, days: int = 365) -> None:
    """One more identity from the authority in ``folder`` (an operator's second laptop)."""
    ca = x509.load_pem_x509_certificate(read_bounded(folder / "ca.pem", PEM_BYTES, "authority"))
    ca_key = serialization.load_pem_private_key(
        read_bounded(folder / "ca.key", PEM_BYTES, "authority key"), None)
    assert isinstance(ca_key, ec.EllipticCurvePrivateKey)
    certificate, key = _issue(name, hosts or {"localhost"}, ca_key, ca, days)
    _write_certificate(folder / f"{name}.pem", certificate)
    _write_key(folder / f"{name}.key", key)


def _as_tls(endpoint: str) -> str:
    proto, _, rest = endpoint.partition("/")
    return f"tls/{rest}" if proto == "tcp" else endpoint


def make(plan: Plan, domain: Domain, out: Path, *, days: int = 365,
         ca_name: str = "zccm domain CA", inputs: tuple[Path, ...] = ()) -> list[str]:
    """Write the authority, the identities and DIR/domain.yaml; returns the files written.
    Every file is checked by the output rule (zccm/files.py) before the first is written:
    none of them may be one of ``inputs`` (the plan, the domain file)."""
    missing = [n for n in plan.nodes if n not in domain.nodes]
    if missing:
        raise UsageError(f"the domain file places no host for node {', '.join(missing)} of "
                         f"plan {plan.name}; add it under 'nodes' with its listen address")
    taken = {OPERATOR, ROUTER} & set(plan.nodes)
    if taken:
        raise UsageError(f"plan {plan.name} has a node called '{taken.pop()}', the name of an "
                         "identity of the domain's own; rename that node")
    out.mkdir(parents=True, exist_ok=True)
    identities = {node: {endpoint_host(ep) for ep in domain.nodes[node].listen}
                  for node in plan.nodes}
    identities[OPERATOR] = set()
    if domain.router:
        identities[ROUTER] = {endpoint_host(ep) for ep in domain.router}
    names = ["ca.pem", "ca.key", *(f"{n}.{kind}" for n in identities for kind in ("pem", "key")),
             "domain.yaml"]
    for name in names:
        check_output(out / name, "--out", inputs=inputs)
    ca_key = _key()
    ca, _ = _issue(ca_name, set(), ca_key, None, days)
    _write_certificate(out / "ca.pem", ca)
    _write_key(out / "ca.key", ca_key)
    for name, hosts in identities.items():
        certificate, key = _issue(name, hosts or {"localhost"}, ca_key, ca, days)
        _write_certificate(out / f"{name}.pem", certificate)
        _write_key(out / f"{name}.key", key)
    document: dict[str, Any] = {
        "mode": domain.mode,
        "lease": domain.lease,
        "nodes": {name: {"listen": [_as_tls(e) for e in entry.listen],
                         "connect": [_as_tls(e) for e in entry.connect]}
                  for name, entry in domain.nodes.items()},
        "tls": {"root_ca_certificate": "ca.pem", "certificates": ".", "enable_mtls": True},
        "access_control": access_rules(plan, router=bool(domain.router)),
    }
    if domain.router:
        document["router"] = [_as_tls(e) for e in domain.router]
    header = (f"# The domain of plan {plan.name} with mutual TLS and the plan's access rules,\n"
              "# made by `zccm certs`. Each host needs this file, ca.pem and its own NAME.pem\n"
              "# and NAME.key (a node's name; 'operator' for launch and the CLI tools).\n")
    write_file(out / "domain.yaml", (header + yaml.safe_dump(document, sort_keys=False)).encode(),
               "--out", inputs=inputs)
    return names
