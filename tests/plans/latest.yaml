name: latest
instances:
  talker: {type: "demo_components:Talker", attributes: {rate: 500, limit: 100}}
  laggard: {type: "demo_components:Laggard"}
connections:
  - {from: talker.count, to: laggard.count}
