# The Pioneer driver against the simulated robot behind ARCOS, with timed moves from Mover.
name: arcos-drive
clock: {source: robot, rate: 2, step: 0.01}
instances:
  robot:
    type: ArcosSim
    attributes: {listen: tcp/127.0.0.1:8101, acceleration: 100000, rotational_acceleration: 100000}
  pioneer: {type: Pioneer, attributes: {address: tcp/127.0.0.1:8101}}
  mover:
    type: "demo_components:Mover"
    attributes: {moves: [[0.3, 0.0, 1.0], [0.0, 0.5, 1.0], [0.2, 0.2, 1.55]]}
connections:
  - {from: mover.command, to: pioneer.command}
  - {from: pioneer.motion_done, to: mover.motion_done}
  - {from: pioneer.pose, to: mover.pose}
  - {uses: mover.simulator, provides: robot.simulator}
