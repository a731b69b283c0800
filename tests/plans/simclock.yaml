# Simulated time at 20x wall speed: sleeps and timers follow it.
name: simclock
clock: {source: prog, rate: 20, step: 0.01}
instances:
  prog: {type: "demo_components:Progressing", attributes: {steps: 20}}
  talker: {type: "demo_components:Talker", attributes: {rate: 10}}
  listener: {type: "demo_components:Listener"}
connections:
  - {from: talker.count, to: listener.count}
