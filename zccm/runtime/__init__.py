"""One container process: its instances, their bindings, executors, servants and clock."""
