# Seed 004's platoon by potential fields (fig. 9), in the seed's scale: robots of 0.1 m,
# each follower's goal 0.2 m behind the robot in front, robots repelling each other and a
# box on the way (the seed's decimetres in metres: eta scaled by the fourth power, 8e-4).
# The leader, robot0, drives to (3, 0); each robot is its own node.
name: fleet-platoon
vars: {robots: 3, spacing: 0.2}
clock: {source: robot0, rate: max, step: 0.01, lead: 0}
instances:
  robot${i}:
    type: PioneerSim
    node: robot${i}
    repeat: {i: robots}
    attributes: {start: ["${-0.3 * i}", "${0.05 * i}", 0], watchdog: 0.5}
  sensor${i}: {type: RangeSensor, node: "robot${i}", repeat: {i: robots}, attributes: {range: 0.3}}
  leader:
    type: PotentialFieldController
    node: robot0
    attributes: {goal: [3, 0], eta: 0.0008, rho0: 0.3, v_max: 0.5}
  follower${i}:
    type: FormationController
    node: robot${i}
    repeat: {i: [1, robots]}
    attributes: {offset: ["${-spacing}", 0], eta: 0.0008, rho0: 0.3, v_max: 0.5, pull: 3}
  world:
    type: World
    node: station
    attributes: {boxes: [[1.5, 0.12, 0.1]], robot_radius: 0.05}
  monitor:
    type: FleetMonitor
    node: station
    attributes: {duration: 20, goal: [3, 0], snapshots: [0, 3, 6, 20], title: "fleet-platoon"}
connections:
  - {from: "robot${i}.pose", to: ["sensor${i}.pose", world.pose, monitor.pose], repeat: {i: robots}}
  - {from: world.scene, to: monitor.scene}
  - {from: world.scene, to: "sensor${i}.scene", repeat: {i: robots}}
  - {from: sensor0.detections, to: leader.detections}
  - {from: leader.command, to: robot0.command}
  - {from: "sensor${i}.detections", to: "follower${i}.detections", repeat: {i: [1, robots]}}
  - {from: "robot${i - 1}.pose", to: "follower${i}.reference", repeat: {i: [1, robots]}}
  - {from: "follower${i}.command", to: "robot${i}.command", repeat: {i: [1, robots]}}
