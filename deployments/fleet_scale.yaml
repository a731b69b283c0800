# N robots in formation, one node each: the virtual structure of fleet_virtual.yaml with the
# robots line abreast, 0.3 m apart, each talking to the robots beside it. N is said once:
#   zccm launch deployments/fleet_scale.yaml --var robots=20
# With a domain file that names a host per node, each robot runs on its own host.
name: fleet-scale
vars: {robots: 5, spacing: 0.3, graph: connected}
clock: {source: monitor, rate: max, step: 0.01}
instances:
  robot${i}:
    type: PioneerSim
    node: robot${i}
    repeat: {i: robots}
    expendable: true  # a robot lost for good: the others go on (the seed's robustness)
    attributes:
      start: [-1.3, "${-0.7 + (i - (robots - 1) / 2) * spacing - 0.05}", 0.2]
      watchdog: 0.5
  structure${i}:
    type: VirtualStructureController
    node: robot${i}
    repeat: {i: robots}
    expendable: true
    attributes:
      index: "${i}"
      robots: "${robots}"
      shape: line
      spacing: "${spacing}"
      graph: "${graph}"
  monitor:
    type: FleetMonitor
    node: station
    attributes:
      duration: 30
      push: {robot: robot0, at: 5, dy: -0.2}
      snapshots: [0, 5, 30]
      title: "fleet-scale"
connections:
  - {from: "robot${i}.pose", to: ["structure${i}.pose", monitor.pose], repeat: {i: robots}}
  - {from: "structure${i}.command", to: "robot${i}.command", repeat: {i: robots}}
  - {from: "structure${i}.error", to: monitor.error, repeat: {i: robots}}
  - {from: "structure${i}.error", to: "structure${i + 1}.neighbour", repeat: {i: "robots - 1"}}
  - {from: "structure${i + 1}.error", to: "structure${i}.neighbour", repeat: {i: "robots - 1"}}
  - {uses: monitor.disturb, provides: robot0.simulator}
