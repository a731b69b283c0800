"""The framework's own tests, one folder per layer of zccm/."""
