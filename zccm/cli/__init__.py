"""The `zccm` command: one module per group of verbs."""
