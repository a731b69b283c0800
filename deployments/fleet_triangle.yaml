# Seed 004's leader-follower triangle by potential fields (fig. 10), in the seed's scale:
# the two followers' goals 0.2 m behind the leader, one on each side; robots repel each
# other (eta 8e-4, the seed's decimetres in metres). No obstacle: the seed's triangle could
# not keep its shape through one. Each robot is its own node.
name: fleet-triangle
vars: {spacing: 0.2}
clock: {source: robot0, rate: max, step: 0.01, lead: 0}
instances:
  robot${i}:
    type: PioneerSim
    node: robot${i}
    repeat: {i: 3}
    attributes: {start: ["${-0.3 * i}", "${0.05 * i}", 0], watchdog: 0.5}
  sensor${i}: {type: RangeSensor, node: "robot${i}", repeat: {i: 3}, attributes: {range: 0.3}}
  leader:
    type: PotentialFieldController
    node: robot0
    attributes: {goal: [3, 0], eta: 0.0008, rho0: 0.3, v_max: 0.5}
  follower${i}:
    type: FormationController
    node: robot${i}
    repeat: {i: [1, 3]}
    attributes:  # robot1 to the leader's left, robot2 to its right
      offset: ["${-spacing}", "${spacing * (3 - 2 * i)}"]
      eta: 0.0008
      rho0: 0.3
      v_max: 0.5
      pull: 3
  world:
    type: World
    node: station
    attributes: {boxes: [], robot_radius: 0.05}
  monitor:
    type: FleetMonitor
    node: station
    attributes: {duration: 20, goal: [3, 0], snapshots: [0, 3, 6, 20], title: "fleet-triangle"}
connections:
  - {from: "robot${i}.pose", to: ["sensor${i}.pose", world.pose, monitor.pose], repeat: {i: 3}}
  - {from: world.scene, to: monitor.scene}
  - {from: world.scene, to: "sensor${i}.scene", repeat: {i: 3}}
  - {from: sensor0.detections, to: leader.detections}
  - {from: leader.command, to: robot0.command}
  - {from: "sensor${i}.detections", to: "follower${i}.detections", repeat: {i: [1, 3]}}
  - {from: robot0.pose, to: "follower${i}.reference", repeat: {i: [1, 3]}}
  - {from: "follower${i}.command", to: "robot${i}.command", repeat: {i: [1, 3]}}
