"""The thesis components: thin shells over zccm.algorithms and zccm.sim, wired by plans."""
