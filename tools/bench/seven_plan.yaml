# Seven instances on two nodes, wired like the thesis system, for measuring launch time.
name: seven
instances:
  pioneer: {type: "bench_components:BenchSource", node: robot}
  odometry: {type: "bench_components:BenchSink", node: robot}
  camera: {type: "bench_components:BenchSource", node: station}
  detector: {type: "bench_components:BenchSink", node: station}
  explorer: {type: "bench_components:BenchSource", node: station}
  mapper: {type: "bench_components:BenchSink", node: station}
  controller: {type: "bench_components:BenchSource", node: station}
connections:
  - {from: pioneer.pose, to: odometry.pose}
  - {from: camera.image, to: detector.image}
  - {from: explorer.blob, to: mapper.blob}
  - {from: detector.pose_echo, to: [explorer.pose_back, controller.pose_back]}
  - {uses: controller.pinger, provides: mapper.pinger}
  - {uses: explorer.pinger, provides: mapper.pinger}
