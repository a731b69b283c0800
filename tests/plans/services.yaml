# Long-running instances for the introspection tools to look at.
name: services
instances:
  talker: {type: "demo_components:Talker", attributes: {rate: 50}}
  listener: {type: "demo_components:Listener"}
  calculator: {type: "demo_components:Calculator"}
connections:
  - {from: talker.count, to: listener.count}
