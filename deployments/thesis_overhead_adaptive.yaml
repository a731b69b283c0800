# Seed 002's setting: a camera straight overhead, rotated by a known theta0 = 0.5 rad, at a
# scale the controller does not know (120 pixels per metre here), with the image centre at
# (320, 240). The AdaptiveCameraController estimates the scale as the robot drives and
# controls on the unicycle's chart; the goal is the image point where the robot starts.
name: thesis-overhead-adaptive
clock: {source: pioneer, rate: max, step: 0.01}
instances:
  pioneer: {type: PioneerSim, node: robot}
  sensor:
    type: SensorMap
    node: robot
    attributes:
      map: "[120*(0.87758*x - 0.47943*y) + 320, 120*(0.47943*x + 0.87758*y) + 240, theta + 0.5]"
  controller: {type: AdaptiveCameraController, node: station}
  experiment:
    type: Experiment
    node: station
    attributes:
      starts: [[-2.0, 0.5, 0.785398], [-1.5, -1.0, 0.3], [1.5, 1.0, -0.4], [1.8, -0.8, 0.2]]
      explore: false
connections:
  - {from: pioneer.pose, to: [sensor.pose, experiment.pose]}
  - {from: sensor.observation, to: [controller.observation, experiment.observation]}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: controller.result, to: experiment.result}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.control, provides: controller.control}
