# A talker on the robot that may be restarted, heard on the station: when the robot's host
# comes back after a long outage, its container is adopted back into the run.
name: adopt
instances:
  talker: {type: "demo_components:Talker", node: robot, restart: on-failure,
           attributes: {rate: 20}}
  listener: {type: "demo_components:Listener", node: station}
connections:
  - {from: talker.count, to: listener.count}
