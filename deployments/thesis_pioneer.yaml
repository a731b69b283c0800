# The thesis's real setting: a Pioneer 3-DX on its laptop's serial port (node robot) and a
# camera on the station PC (node station) watching the robot's beacon. The method learns from
# the detector's (u, v, heading) in the image; the robot's odometry only carries observations
# to the present. Time is the wall clock. Before each control run the driver asks (in the log)
# for the robot to be put at that start, and waits `place_wait` s. Final distances are the
# robot's odometry from where the exploration began: measure the real one on the floor.
# What a lab changes: pioneer.address (the port; baud 9600, 38400 after connect if the robot
# allows), camera.source (device index, file or rtsp:// URL), the detector's beacon colours,
# the starts, and place_wait. The driver makes timed moves of whole robot cycles within the
# robot's acceleration ramps (read from its CONFIG packet: a P3-DX's own, 300 mm/s^2 and 100
# deg/s^2, unless pioneer.acceleration and rotational_acceleration raise them) and ends them
# on odometry; the explorer scales its probes to the steps the driver says it makes; the
# controller steps, one timed move per observation. docs/pioneer.md: the steps, the first
# moves with the wheels off the floor (deployments/pioneer_check.yaml). On the operator's host:
#   zccm launch deployments/thesis_pioneer.yaml --domain domain.yaml
name: thesis-pioneer
instances:
  pioneer:
    type: Pioneer
    node: robot
    attributes:
      address: serial:///dev/ttyUSB0?baud=9600
      baud_after_connect: 38400
      robot_class: Pioneer
      subclass: p3dx-sh
      teleport: odometry
      place_wait: 30
      watchdog: 1.0
  odometry: {type: Odometry, node: robot}
  # a move the firmware did not take is made again, at about its own pace: the wait for its
  # MotionDone covers that (the default, 5 s beyond its duration, is for a simulator)
  explorer: {type: Explorer, node: robot, attributes: {move_timeout: 10.0}}
  controller: {type: Controller, node: robot, attributes: {step: 0.1}}
  camera:
    type: Camera
    node: station
    attributes: {source: "0"}
  detector: {type: BeaconDetector, node: station}
  mapper: {type: Mapper, node: station}
  experiment:
    type: Experiment
    node: station
    attributes:
      starts: [[-1.0, 0.3, 0.5]]
      run_timeout: 60
connections:
  - {from: pioneer.pose, to: experiment.pose}
  - {from: pioneer.ticks, to: odometry.ticks}
  - {from: odometry.estimate, to: controller.odometry}
  - {from: pioneer.motion_done, to: [explorer.motion_done, controller.motion_done]}
  - {from: camera.image, to: [detector.image, experiment.image]}
  - {from: detector.observation, to: [explorer.observation, controller.observation, experiment.observation]}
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
