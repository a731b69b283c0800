# Seed 003's Algorithm 1 as a baseline: the Pioneer simulated with its dynamics (seed
# 003's two wheel robot, m = J = 10, torques at the wheels), driven from the thesis's start to
# the origin by a flat plan tracked with the seed's model-free adaptive law, sampled every
# 2 ms. It knows the robot's structure and reads its pose; the method knows neither.
name: thesis-h1-seed003
clock: {source: pioneer, rate: max, step: 0.002, lead: 0}  # exact: each torque on the next step
instances:
  pioneer:
    type: PioneerSim
    node: robot
    attributes: {dynamics: torque, rate: 500}
  controller: {type: ReducedAdaptiveController, node: station}
  experiment:
    type: Experiment
    node: station
    attributes: {starts: [[-2.0, 0.5, 0.785398]], explore: false}
connections:
  - {from: pioneer.pose, to: [experiment.pose, controller.pose]}
  - {from: controller.torque, to: pioneer.torque}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: controller.result, to: experiment.result}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.control, provides: controller.control}
