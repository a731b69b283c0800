# A clock 20x wall speed with a consumer that cannot keep up: the clock waits for it.
name: lockstep
clock: {source: ticker, rate: 20, step: 0.01, lead: 0.05}
instances:
  ticker: {type: "demo_components:Ticker", node: robot}
  straggler: {type: "demo_components:Straggler", node: station}
connections:
  - {from: ticker.clocked, to: straggler.clocked}
