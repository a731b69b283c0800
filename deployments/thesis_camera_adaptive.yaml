# The adaptive overhead-camera controller of seed 002 on the thesis's camera instead: a PTZ
# camera 6 m behind and 4.5 m above the origin, tilted 37 degrees down (thesis_camera.yaml),
# not overhead. The controller takes its pixels for an overhead view (image v down, image
# axes along the floor's: rotation 0) and estimates one scale: how far that carries is what
# this plan measures. No exploration.
name: thesis-camera-adaptive
clock: {source: pioneer, rate: 2, step: 0.01}
instances:
  pioneer:
    type: PioneerSim
    node: robot
    attributes: {max_speed: 1.2, max_turn_rate: 5.236, odometry_noise: 0.0075}
  controller:
    type: AdaptiveCameraController
    node: robot
    attributes: {v_down: true}
  camera:
    type: SimCamera
    node: station
    attributes: {width: 1920, height: 1080, fps: 15, latency: 0.1}
  detector: {type: BeaconDetector, node: station}
  experiment:
    type: Experiment
    node: station
    attributes:
      starts: [[-2.0, 0.5, 0.785398], [-1.5, -1.0, 0.3], [1.5, 1.0, -0.4], [1.8, -0.8, 0.2]]
      explore: false
connections:
  - {from: pioneer.pose, to: [camera.pose, experiment.pose]}
  - {from: camera.image, to: [detector.image, experiment.image]}
  - {from: detector.observation, to: [controller.observation, experiment.observation]}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: controller.result, to: experiment.result}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.control, provides: controller.control}
