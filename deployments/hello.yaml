# zccm's hello world: two logical nodes on this machine, an event stream and a facet call.
name: hello
instances:
  counter: {type: "hello_components:Counter", node: robot, attributes: {rate: 50}}
  calculator: {type: "hello_components:Calculator", node: robot}
  checker: {type: "hello_components:Checker", node: station, attributes: {expect: 100}}
connections:
  - {from: counter.count, to: checker.count}
  - {uses: checker.arithmetic, provides: calculator.arithmetic}
