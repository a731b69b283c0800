# The thesis's Matlab experiment with sensor map H3 = (x + e^y, e^x - y, theta^3): simulated Pioneer with no
# velocity limits and no noise, explored from the origin, then controlled to it from
# (-2, 0.5, pi/4). Simulated time runs as fast as the instances go.
name: thesis-h3
clock: {source: pioneer, rate: max, step: 0.01}
instances:
  pioneer: {type: PioneerSim, node: robot}
  odometry: {type: Odometry, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H3}}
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
