"""Tests of zccm/data/."""
