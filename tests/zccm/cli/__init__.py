"""Tests of zccm/cli/."""
