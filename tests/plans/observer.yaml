# One instance that counts thesis observations and poses: replays are remapped onto it.
name: observer
instances:
  listener: {type: "demo_components:Observer"}
