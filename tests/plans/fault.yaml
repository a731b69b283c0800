# A finite listener on node b that needs the talker on node a: losing a must end the launch.
name: fault
instances:
  talker: {type: "demo_components:Talker", node: a, attributes: {rate: 50}}
  listener:
    type: "demo_components:Listener"
    node: b
    finite: true
    attributes: {expect: 1000000}
connections:
  - {from: talker.count, to: listener.count}
