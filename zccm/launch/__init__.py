"""Bringing a plan up and down: launcher, supervisor, hosts, node managers, router."""
