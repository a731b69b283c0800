# A frame source and its sink on two nodes of one host: frames go through shared memory.
name: frames
instances:
  painter: {type: "demo_components:Painter", node: camera_pc}
  checker: {type: "demo_components:FrameChecker", node: viewer}
connections:
  - {from: painter.frame, to: checker.frame}
