"""Tests of zccm/runtime/."""
