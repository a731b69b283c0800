# Seed 004's navigation by potential fields (fig. 6): one robot from the origin to (10, 0)
# through two boxes of 0.6 m, sensed by its range sensor over the shared world. The
# sinusoid of fig. 5 instead:
#   zccm launch deployments/fleet_track.yaml --set controller.path=sinusoid --set world.boxes=[]
name: fleet-track
clock: {source: robot, rate: max, step: 0.01}
instances:
  robot: {type: PioneerSim, node: robot, attributes: {watchdog: 0.5}}
  sensor: {type: RangeSensor, node: robot, attributes: {range: 3.0}}
  controller: {type: PotentialFieldController, node: robot, attributes: {goal: [10, 0]}}
  world:
    type: World
    node: world
    attributes: {boxes: [[4, -1, 0.6], [6, 2, 0.6]], robot_radius: 0.5}
  monitor:
    type: FleetMonitor
    node: world
    attributes: {duration: 30, goal: [10, 0], snapshots: [], title: "fleet-track"}
connections:
  - {from: robot.pose, to: [sensor.pose, world.pose, monitor.pose]}
  - {from: world.scene, to: [sensor.scene, monitor.scene]}
  - {from: sensor.detections, to: controller.detections}
  - {from: controller.command, to: robot.command}
