"""`zccm validate` and `zccm certs`: what is done with a plan before launching it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from zccm.cli.arguments import Verbs, days, output_folder, plan_arguments
from zccm.deploy.domain import load_domain
from zccm.deploy.plan import load_plan
from zccm.errors import PlanError, UsageError


def add_verbs(verbs: Verbs) -> None:
    plan_arguments(verbs.add("validate", validate, "check a plan (and domain) without launching"))
    p = verbs.add("certs", certs, "make a CA, certificates and a locked-down domain file")
    plan_arguments(p)
    p.add_argument("--out", required=True, metavar="DIR", help="where the files go")
    p.add_argument("--days", type=days, default=365, help="validity (default: 365)")


def validate(args: argparse.Namespace) -> int:
    plan = load_plan(args.plan, overrides=args.set, variables=args.var)
    if args.domain:
        domain = load_domain(args.domain)
        missing = sorted(set(plan.nodes) - set(domain.nodes))
        if missing:
            raise PlanError([f"{args.domain}: nodes: no entry for plan node(s)"
                             f" {', '.join(missing)}"])
        for warning in domain.warnings():
            print(f"warning: {args.domain}: {warning}", file=sys.stderr)
    for warning in plan.warnings:
        print(f"warning: {warning}", file=sys.stderr)
    print(f"{args.plan}: ok ({len(plan.instances)} instances on {len(plan.nodes)} node(s),"
          f" {sum(len(s) for s in plan.events.values())} event and {len(plan.facets)}"
          " facet connections)")
    return 0


def certs(args: argparse.Namespace) -> int:
    from zccm.security.access import reach
    from zccm.security.certs import make

    if not args.domain:
        raise UsageError("zccm certs needs --domain FILE: the hosts' addresses go into the "
                         "certificates")
    plan = load_plan(args.plan, overrides=args.set, variables=args.var)
    out = output_folder(args.out, "--out")
    written = make(plan, load_domain(args.domain, plain=True), out, days=args.days,
                   inputs=(plan.source, Path(args.domain)))
    print(f"wrote {len(written)} files to {out}: {', '.join(written)}", file=sys.stderr)
    print(f"give each host {out}/domain.yaml, ca.pem and its own NAME.pem and NAME.key; "
          "keep ca.key to yourself", file=sys.stderr)
    print("what each node's key lets its host do to the instances of other nodes (the "
          "operator's: everything):", file=sys.stderr)
    for node, lines in reach(plan).items():
        print(f"  {node}: {'; '.join(lines) or 'nothing'}", file=sys.stderr)
    return 0
