name: unbound
instances:
  unbound: {type: "demo_components:Unbound"}
