"""The plan as the domain's access policy: Zenoh access-control rules derived from who hosts what.

Every process of the domain applies the same rules to the peers it is linked to, each known
by its certificate's common name: a node by its name, the operator (launch, record, every
CLI tool) as ``operator``. What comes *from* a node is allowed only on its own keys: puts on
the outputs of the instances placed on it, subscriptions to what they read, the queryables
of their facets and admin servants, calls to the facets they use, their liveliness tokens.
What goes *to* a node is what it asked for: the data it reads and the answers to its calls
(declarations carry no data and go to everyone). Admin operations, node-manager assignments,
container control, clock control and event injection (a put on a sink's own key, which
``zccm pub`` uses) are the operator's alone. Anyone else is denied everything.

Zenoh's ``*`` and ``**`` never match a chunk that starts with ``@``, so the operator's keys
are the data keys and every pattern of ``protocol.CONTROL``, one shape at a time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import zenoh

from zccm.deploy.domain import OPERATOR, ROUTER
from zccm.deploy.plan import Plan
from zccm.deploy.wiring import NodePart
from zccm.wire import keys
from zccm.wire.protocol import CONTROL

ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "declare_queryable", "reply",
                "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]
DECLARATIONS = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber",
                "liveliness_query"]


@dataclass
class NodeKeys:
    """The keys one node's processes use, by what they do with them."""

    publishes: set[str] = field(default_factory=set)
    reads: set[str] = field(default_factory=set)
    serves: set[str] = field(default_factory=set)
    calls: set[str] = field(default_factory=set)
    tokens: set[str] = field(default_factory=set)
    watches: set[str] = field(default_factory=set)


def node_keys(part: NodePart) -> NodeKeys:
    """The keys the processes of one node use, from its part of the plan."""
    name, node = part.deployment, part.node
    used = NodeKeys(
        tokens={keys.alive(name, node, "*"), keys.container_alive(name, node),
                keys.node_alive(node)},
        serves={keys.container_control(name, node, "*"), keys.node_manager(node, "*"),
                keys.clock_reached(name, f"{node}/*")},
        publishes={keys.clock_reached(name, f"{node}/*")},
        reads={keys.clock(name)},
        watches={keys.launch_claim("*", node, "*")},  # its node manager serves any plan
    )
    for wiring in part.instances:
        instance = wiring.instance
        used.serves.add(keys.admin(name, instance, "*"))
        used.publishes.add(keys.admin_events(name, instance))
        used.publishes.update(keys.data(name, instance, port) for port in wiring.sinks)
        for port, sources in wiring.sources.items():
            used.reads.add(keys.data(name, instance, port))
            used.reads.update(keys.data(name, s.instance, s.port) for s in sources)
        used.serves.update(keys.operation(name, instance, port, "*") for port in wiring.facets)
        used.calls.update(keys.operation(name, provider.instance, provider.port, "*")
                          for provider in wiring.providers.values())
    if part.clock_node == node:
        used.publishes.add(keys.clock(name))
        used.serves.add(keys.clock_control(name))
        used.reads.add(keys.clock_reached(name))
        used.calls.add(keys.clock_reached(name))
        used.watches.update({keys.container_alive(name), keys.launch_claims(name)})
    return used


def _rule(rule_id: str, flow: str, messages: list[str], key_exprs: set[str]) -> dict[str, Any]:
    return {"id": rule_id, "permission": "allow", "flows": [flow], "messages": messages,
            "key_exprs": sorted(key_exprs)}


def operator_keys() -> list[str]:
    """Every key shape of every deployment: the data, every control key, and the one
    queryable an instance's admin servant declares for all its operations."""
    return sorted({keys.deployment_data(), keys.admin("*", "*", "*"),
                   *(control.pattern for control in CONTROL)})


def access_rules(plan: Plan, router: bool = False) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for a domain that runs ``plan``.

    A router forwards for everyone and applies these rules itself to each sender, so the
    processes linked to it take from it whatever it passes on."""
    trusted = [OPERATOR, ROUTER] if router else [OPERATOR]
    rules = [{"id": OPERATOR, "permission": "allow", "flows": ["ingress", "egress"],
              "messages": ALL_MESSAGES, "key_exprs": operator_keys()}]
    subjects = [{"id": name, "cert_common_names": [name]} for name in trusted]
    policies = [{"id": OPERATOR, "rules": [OPERATOR], "subjects": trusted}]
    for node in plan.nodes:
        used = node_keys(plan.part(node))
        # from the node: what it does itself; to the node: what it asked for
        from_node = [
            _rule(f"{node} publishes", "ingress", ["put", "delete"], used.publishes),
            _rule(f"{node} reads", "ingress", ["declare_subscriber"], used.reads),
            _rule(f"{node} serves", "ingress", ["declare_queryable", "reply"], used.serves),
            _rule(f"{node} calls", "ingress", ["query"], used.calls),
            _rule(f"{node} lives", "ingress", ["liveliness_token"], used.tokens),
            _rule(f"{node} watches", "ingress", ["declare_liveliness_subscriber",
                                                 "liveliness_query"], used.watches),
        ]
        to_node = [
            _rule(f"to {node}: what it reads", "egress", ["put", "delete"], used.reads),
            _rule(f"to {node}: answers to its calls", "egress", ["reply"], used.calls),
            _rule(f"to {node}: calls to it", "egress", ["query"], used.serves),
            _rule(f"to {node}: who it watches", "egress", ["liveliness_token"], used.watches),
            # who subscribes, serves or watches carries no data, and a tool's declarations
            # are wide (zccm/DEPLOYMENT/**): Zenoh allows a key only inside a rule's keys
            _rule(f"to {node}: declarations", "egress", DECLARATIONS, set(operator_keys())),
        ]
        granted = [r for r in from_node + to_node if r["key_exprs"]]
        rules.extend(granted)
        subjects.append({"id": node, "cert_common_names": [node]})
        policies.append({"id": node, "rules": [r["id"] for r in granted], "subjects": [node]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": subjects, "policies": policies}


def reach(plan: Plan) -> dict[str, list[str]]:
    """What each node's certificate lets its host do to instances placed elsewhere: the
    inputs it feeds and the facets it calls, as the rules above allow them. Any content on
    those keys is allowed, so a node that feeds a robot's command input can drive it."""
    node_of = {name: spec.node for name, spec in plan.instances.items()}
    found: dict[str, list[str]] = {node: [] for node in plan.nodes}
    for source, sinks in plan.events.items():
        for sink in sinks:
            if node_of[sink.instance] != node_of[source.instance]:
                found[node_of[source.instance]].append(
                    f"feeds {sink.instance}.{sink.port} on {node_of[sink.instance]} "
                    f"(from {source.instance}.{source.port})")
    for user, provider in plan.facets.items():
        if node_of[provider.instance] != node_of[user.instance]:
            found[node_of[user.instance]].append(
                f"calls {provider.instance}.{provider.port} on {node_of[provider.instance]} "
                f"(for {user.instance}.{user.port})")
    return {node: sorted(set(lines)) for node, lines in found.items()}


def permits(section: dict[str, Any], identity: str, message: str, key: str) -> bool:
    """Whether Zenoh's ``access_control`` section lets ``identity`` (a certificate's common
    name) send ``message`` on keys matching ``key`` to the processes that apply it: some
    rule of its policies allows it on a key that meets ``key``, and none denies it."""
    if not section.get("enabled", False):
        return True
    subjects = {subject["id"] for subject in section.get("subjects", [])
                if identity in subject.get("cert_common_names", [])}
    ruled = {rule_id for policy in section.get("policies", [])
             if subjects & set(policy.get("subjects", [])) for rule_id in policy.get("rules", [])}
    asked = zenoh.KeyExpr(key)
    verdicts = {rule["permission"] for rule in section.get("rules", [])
                if rule["id"] in ruled and "ingress" in rule.get("flows", ["ingress"])
                and message in rule.get("messages", [])
                and any(zenoh.KeyExpr(expr).intersects(asked) for expr in rule["key_exprs"])}
    if "deny" in verdicts:
        return False
    return "allow" in verdicts or section.get("default_permission") == "allow"
