"""What a component author writes: components, ports, interfaces, messages, lifecycle,
clock. No Zenoh."""
