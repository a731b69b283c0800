# PPO (stable-baselines3) in the thesis's plan with sensor map H3: the policy sees s only,
# steers with u1 = 1 fixed, and each run ends where the true pose reaches x = 0, as in
# training (sim/steering_env.py). Needs the baselines extra and a policy trained on H3:
#   python tools/compare_baselines.py   (writes out/baselines/policies/ppo-converged-H3-seed0.zip)
name: thesis-h3-ppo
clock: {source: pioneer, rate: max, step: 0.01}
instances:
  pioneer: {type: PioneerSim, node: robot}
  sensor: {type: SensorMap, node: robot, attributes: {map: H3}}
  controller:
    type: PolicyController
    node: station
    attributes: {policy: out/baselines/policies/ppo-converged-H3-seed0.zip}
  experiment:
    type: Experiment
    node: station
    attributes: {starts: [[-2.0, 0.5, 0.785398]], explore: false, goal_line: true}
connections:
  - {from: pioneer.pose, to: [sensor.pose, experiment.pose]}
  - {from: sensor.observation, to: [controller.observation, experiment.observation]}
  - {from: controller.command, to: [pioneer.command, experiment.command]}
  - {from: controller.result, to: experiment.result}
  - {uses: experiment.simulator, provides: pioneer.simulator}
  - {uses: experiment.control, provides: controller.control}
