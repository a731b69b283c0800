# H1 on MobileSim or AMRISim: start the simulator first (it listens on 127.0.0.1:8101; AMRISim
# with --no-error, as the sensor here is its odometry), then
# `zccm launch deployments/thesis_h1_mobilesim.yaml`. The `Pioneer` driver is the only robot in
# the plan: the sensor map reads the driver's pose (the simulator's odometry: all it reports),
# the experiment puts the robot at each start with SIM_SET_POSE, and time is the wall clock,
# as the simulator's. The driver makes each timed move of whole 100 ms cycles within the
# simulator's ramps (raised here by SETA and SETRA at connect; AMRISim takes any) and ends it
# on odometry; the explorer scales its probes to the steps the driver says it makes; the
# controller steps, one timed move of 0.1 s per observation. docs/pioneer.md has the steps.
# Without a simulator, `zccm launch deployments/arcos_sim.yaml` stands in for it.
name: thesis-h1-mobilesim
instances:
  pioneer:
    type: Pioneer
    node: robot
    attributes:
      address: tcp/127.0.0.1:8101
      teleport: simulator
      odometry_tolerance: [2.0, 1.0]  # mm, deg: its SIPs give whole degrees
      acceleration: 20000
      rotational_acceleration: 20000
  odometry: {type: Odometry, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H1}}
  explorer: {type: Explorer, node: station}
  mapper: {type: Mapper, node: station}
  controller: {type: Controller, node: station, attributes: {step: 0.1}}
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
  - {uses: explorer.moves, provides: pioneer.moves}
  - {uses: experiment.control, provides: controller.control}
