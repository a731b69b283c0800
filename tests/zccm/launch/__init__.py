"""Tests of zccm/launch/."""
