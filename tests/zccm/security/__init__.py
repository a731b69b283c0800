"""Tests of zccm/security/."""
