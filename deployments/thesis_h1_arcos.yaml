# H1 through the protocol of a real Pioneer: the `Pioneer` driver talks ARCOS over TCP to
# `ArcosSim`, the simulated robot, as it would to MobileSim or to the robot's serial port. The
# thesis components are those of thesis_h1.yaml; the sensor map reads the simulator's true
# pose. As on every plan with a Pioneer, the driver makes moves of whole robot cycles, the
# explorer scales its probes to the steps the driver says it makes, and the controller steps
# (one timed move of 0.1 s per observation): speeds change once per 100 ms SIP, which a
# continuous law does not follow. Simulated time runs at 2x wall speed; ArcosSim's firmware
# cycles every 10 ms (`--set robot.cycle=0.1`: 100 ms, as Stage, MobileSim and AMRISim).
name: thesis-h1-arcos
clock: {source: robot, rate: 2, step: 0.01}
instances:
  robot:
    type: ArcosSim
    node: robot
    # the thesis model: velocities reached at once, as PioneerSim by default
    attributes: {listen: tcp/127.0.0.1:8101, acceleration: 100000, rotational_acceleration: 100000}
  pioneer: {type: Pioneer, node: robot, attributes: {address: tcp/127.0.0.1:8101}}
  odometry: {type: Odometry, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H1}}
  # a move the firmware did not take is made again, at about its own pace: the wait for its
  # MotionDone covers that (the default, 5 s beyond its duration, is for a simulator)
  explorer: {type: Explorer, node: station, attributes: {move_timeout: 10.0}}
  mapper: {type: Mapper, node: station}
  controller: {type: Controller, node: station, attributes: {step: 0.1}}
  experiment:
    type: Experiment
    node: station
    attributes: {starts: [[-2.0, 0.5, 0.785398]]}
connections:
  - {from: robot.pose, to: [sensor.pose, experiment.pose]}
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
  - {uses: experiment.simulator, provides: robot.simulator}
  - {uses: experiment.exploration, provides: explorer.exploration}
  - {uses: explorer.moves, provides: pioneer.moves}
  - {uses: experiment.control, provides: controller.control}
