# The driver's own Simulator facet: SIM_SET_POSE to a start, its odometry re-based there.
name: arcos-teleport
clock: {source: robot, rate: 2, step: 0.01}
instances:
  robot:
    type: ArcosSim
    attributes: {listen: tcp/127.0.0.1:8101}
  pioneer:
    type: Pioneer
    attributes: {address: tcp/127.0.0.1:8101, teleport: simulator, acceleration: 30000,
                 rotational_acceleration: 30000}
  mover:
    type: "demo_components:Mover"
    attributes: {start: [1.0, -0.5, 1.5708], moves: [[0.3, 0.0, 1.0], [0.0, 0.5, 1.0]]}
connections:
  - {from: mover.command, to: pioneer.command}
  - {from: pioneer.motion_done, to: mover.motion_done}
  - {from: pioneer.pose, to: mover.pose}
  - {from: robot.pose, to: mover.world}
  - {uses: mover.simulator, provides: pioneer.simulator}
