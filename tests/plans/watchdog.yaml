# A robot driven by a commander on another host: when that host goes, the robot must stop.
name: watchdog
instances:
  pioneer: {type: PioneerSim, node: robot, attributes: {watchdog: 1.0}}
  commander: {type: "demo_components:Commander", node: station}
connections:
  - {from: commander.command, to: pioneer.command}
