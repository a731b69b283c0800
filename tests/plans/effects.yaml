# A connection's effects in simulated time: the talker counts at 10 Hz; one listener hears
# it held 0.25 s, offset by 1000 and sampled every 0.5 s, another through a lossy link.
name: effects
clock: {source: prog, rate: max, step: 0.01, lead: 0}
instances:
  prog: {type: "demo_components:Progressing", attributes: {steps: 60}}
  talker: {type: "demo_components:Talker", node: a, attributes: {rate: 10}}
  sampled: {type: "demo_components:Listener", node: b}
  lossy: {type: "demo_components:Listener", node: a}
connections:
  - {from: talker.count, to: sampled.count, delay: 0.25, offset: {n: 1000}, sample: 0.5}
  - {from: talker.count, to: lossy.count, drop: 0.5, seed: 7}
