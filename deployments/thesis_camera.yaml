# The thesis's real experiment, in simulation: the Pioneer and its laptop (node robot) watched
# by an off-board PTZ camera on a station PC (node station). The method learns from the beacon
# detector's (u, v, heading) in the image, never from the pose. 1920x1080 at 15 fps, 100 ms
# from capture to publication, the real Pioneer's velocity limits, MobileSim's odometry noise.
# Four starts inside the camera's view. Simulated time runs at twice wall speed: the camera
# renders and JPEG-encodes every frame, the detector decodes every one.
name: thesis-camera
clock: {source: pioneer, rate: 2, step: 0.01}
instances:
  pioneer:
    type: PioneerSim
    node: robot
    attributes: {max_speed: 1.2, max_turn_rate: 5.236, odometry_noise: 0.0075}
  odometry: {type: Odometry, node: robot}
  # The image heading of a tilted camera changes as the robot drives, unlike the heading
  # of a map: the search then reads the drive as turning, and the decoupling's mix is
  # spurious (docs/method.md, Limits). The wheels here are equal: decoupling is off.
  explorer: {type: Explorer, node: robot, attributes: {decouple: false}}
  controller: {type: Controller, node: robot}
  camera:
    type: SimCamera
    node: station
    attributes: {width: 1920, height: 1080, fps: 15, latency: 0.1}
  detector: {type: BeaconDetector, node: station}
  mapper: {type: Mapper, node: station}
  experiment:
    type: Experiment
    node: station
    attributes:
      starts: [[-2.0, 0.5, 0.785398], [-1.5, -1.0, 0.3], [1.5, 1.0, -0.4], [1.8, -0.8, 0.2]]
connections:
  - {from: pioneer.pose, to: [camera.pose, experiment.pose]}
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
  - {uses: experiment.control, provides: controller.control}
