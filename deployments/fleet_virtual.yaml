# Seed 004's virtual structure (figs. 11, 12): three robots in an equilateral triangle of
# 0.3 m about a virtual centre on x = 0.05 t - 1.2, y = -0.7, each robot its own node;
# robot 3 (robot2 here) is pushed 0.2 m in -y at t = 5 s. The disconnected graph, and the
# neighbours' link sampled and quantized (the seed's communication constraints):
#   zccm launch deployments/fleet_virtual.yaml --var graph=disconnected
#   zccm launch deployments/fleet_virtual.yaml --var period=0.5 --var step=0.01
name: fleet-virtual
vars:
  robots: 3  # the seed's three: its communication graph below is written for them
  graph: connected
  period: 0  # s: the neighbours' link sampled every period (0: as it comes)
  step: 0  # m, rad: their errors quantized to this step (0: exact)
  starts: [[-1.3, -0.6, 0.3], [-1.2, -0.7, 0.0], [-1.1, -0.8, -0.5]]  # the seed's (59)
clock: {source: monitor, rate: max, step: 0.01, lead: 0}
instances:
  robot${i}:
    type: PioneerSim
    node: robot${i}
    repeat: {i: robots}
    expendable: true  # a robot lost for good: the others go on (the seed's robustness)
    attributes:
      start: "${starts[i]}"
      watchdog: 0.5
  structure${i}:
    type: VirtualStructureController
    node: robot${i}
    repeat: {i: robots}
    expendable: true
    attributes: {index: "${i}", robots: "${robots}", graph: "${graph}", shape: triangle}
  monitor:
    type: FleetMonitor
    node: station
    attributes:
      duration: 30
      push: {robot: robot2, at: 5, dy: -0.2}
      title: "fleet-virtual (${graph} graph)"
connections:
  - {from: "robot${i}.pose", to: ["structure${i}.pose", monitor.pose], repeat: {i: robots}}
  - {from: "structure${i}.command", to: "robot${i}.command", repeat: {i: robots}}
  - {from: "structure${i}.error", to: monitor.error, repeat: {i: robots}}
  # the communication graph of the seed's fig. 4: robot 1 (structure0) talks with both others
  - {from: structure0.error, to: [structure1.neighbour, structure2.neighbour],
     sample: "${period}", quantize: "${step}"}
  - {from: structure1.error, to: structure0.neighbour, sample: "${period}", quantize: "${step}"}
  - {from: structure2.error, to: structure0.neighbour, sample: "${period}", quantize: "${step}"}
  - {uses: monitor.disturb, provides: robot2.simulator}
