"""Tests of zccm/deploy/."""
