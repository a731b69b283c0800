# The plan the transport benchmark runs: one instance per process, both directions wired.
name: bench
instances:
  source: {type: "bench_components:BenchSource", node: tx}
  sink: {type: "bench_components:BenchSink", node: rx}
connections:
  - {from: source.blob, to: sink.blob}
  - {from: source.image, to: sink.image}
  - {from: source.pose, to: sink.pose}
  - {from: sink.blob_echo, to: source.blob_back}
  - {from: sink.image_echo, to: source.image_back}
  - {from: sink.pose_echo, to: source.pose_back}
  - {uses: source.pinger, provides: sink.pinger}
