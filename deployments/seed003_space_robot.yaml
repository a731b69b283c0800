# Seed 003's free-flying space robot (its section 3.3): the platform turned from 0 to 20
# degrees by loops of its two-link arm, the only actuators, with the kinematic map's
# parameters guessed at half their value and estimated by Lemma 3 after each trajectory
# (algorithms/geometric_phase.py). Every 2 ms of the exact clock, as the seed samples.
name: seed003-space-robot
clock: {source: robot, rate: max, step: 0.002, lead: 0}
instances:
  robot: {type: SpaceRobotSim, node: robot}
  controller: {type: SpaceRobotController, node: station}
connections:
  - {from: robot.state, to: controller.state}
  - {from: controller.torques, to: robot.torques}
