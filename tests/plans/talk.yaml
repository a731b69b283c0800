name: talk
instances:
  talker: {type: "demo_components:Talker", attributes: {rate: 50, limit: 40}}
  listener: {type: "demo_components:Listener"}
  calculator: {type: "demo_components:Calculator"}
  caller: {type: "demo_components:Caller"}
connections:
  - {from: talker.count, to: listener.count}
  - {uses: caller.arithmetic, provides: calculator.arithmetic}
