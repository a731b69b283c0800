# The reference for the method: the same time-axis control with the true model of the robot
# (the unicycle's exact chained chart, its drive) on odometry from a known start mark,
# instead of a chart learned from the sensors. No exploration. Seed 004's poles are
# --set controller.poles=[-3,-3].
name: thesis-h1-known
clock: {source: pioneer, rate: max, step: 0.01}
instances:
  pioneer: {type: PioneerSim, node: robot}
  odometry: {type: Odometry, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H1}}
  controller: {type: KnownModelController, node: station}
  experiment:
    type: Experiment
    node: station
    attributes: {starts: [[-2.0, 0.5, 0.785398]], explore: false}
connections:
  - {from: pioneer.pose, to: [sensor.pose, experiment.pose, controller.pose]}
  - {from: pioneer.ticks, to: odometry.ticks}
  - {from: odometry.estimate, to: controller.odometry}
  - {from: pioneer.motion_done, to: controller.motion_done}
  - {from: sensor.observation, to: experiment.observation}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: controller.result, to: experiment.result}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.control, provides: controller.control}
