"""Plans and domains, checked before anything starts, and the wiring the runtime is given."""
