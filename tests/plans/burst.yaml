# A source that pushes in bursts and its sinks on another node: pushes travel in batches.
name: burst
instances:
  burster: {type: "demo_components:Burster", node: sender}
  tally: {type: "demo_components:Tally", node: receiver}
  laggard: {type: "demo_components:Laggard", node: receiver, attributes: {work: 0.0}}
connections:
  - {from: burster.count, to: tally.count}
  - {from: burster.frame, to: tally.frame}
  - {from: burster.count, to: laggard.count}
