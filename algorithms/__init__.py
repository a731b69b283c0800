"""The thesis's method and its vision as plain code, no Zenoh: exploration, the RBF map, the
time-axis control law, beacon finding. Components (zccm.components) are shells over these."""
