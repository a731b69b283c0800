# Two logical nodes: events and facet calls cross between their containers.
name: two-nodes
instances:
  talker: {type: "demo_components:Talker", node: robot, attributes: {rate: 100}}
  calculator: {type: "demo_components:Calculator", node: robot}
  listener:
    type: "demo_components:Listener"
    node: station
    finite: true
    attributes: {expect: 40}
  caller: {type: "demo_components:Caller", node: station}
connections:
  - {from: talker.count, to: listener.count}
  - {uses: caller.arithmetic, provides: calculator.arithmetic}
