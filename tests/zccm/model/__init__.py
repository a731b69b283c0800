"""Tests of zccm/model/."""
