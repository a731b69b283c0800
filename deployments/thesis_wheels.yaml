# The thesis's extension (slide 39): unequal wheel radii, R = r_l / r_r = 1.5, so both inputs
# move every axis; R = 1.8 by `--set pioneer.wheel_radius_ratio=1.8`. Sensor map H1, start
# (-2, 0.5, pi/4), simulated time as fast as the instances go.
name: thesis-wheels
clock: {source: pioneer, rate: max, step: 0.01}
instances:
  # axle 2.0: the slide's matrix exactly ((R +- 1)/2 entries); a real 0.33 m axle makes the
  # same R a far stronger curve.
  pioneer: {type: PioneerSim, node: robot, attributes: {wheel_radius_ratio: 1.5, axle: 2.0}}
  odometry: {type: Odometry, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H1}}
  # The drive input turns the robot too: the explorer learns the input mix first, as it
  # always does (docs/method.md).
  explorer: {type: Explorer, node: station}
  mapper: {type: Mapper, node: station}
  controller: {type: Controller, node: station}
  experiment:
    type: Experiment
    node: station
    attributes: {starts: [[-2.0, 0.5, 0.785398]]}
connections:
  - {from: pioneer.pose, to: [sensor.pose, experiment.pose]}
  - {from: pioneer.ticks, to: odometry.ticks}
  - {from: odometry.estimate, to: controller.odometry}
  - {from: pioneer.motion_done, to: [explorer.motion_done, controller.motion_done]}
  - {from: sensor.observation, to: [explorer.observation, controller.observation, experiment.observation]}
  - {from: explorer.command, to: pioneer.command}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: explorer.dataset, to: [mapper.dataset, experiment.dataset]}
  - {from: mapper.fit, to: experiment.fit}
  - {from: controller.result, to: experiment.result}
  - {uses: controller.mapping, provides: mapper.mapping}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.exploration, provides: explorer.exploration}
  - {uses: experiment.control, provides: controller.control}
