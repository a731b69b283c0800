"""Tests of zccm/wire/."""
