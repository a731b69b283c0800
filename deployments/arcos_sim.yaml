# A simulated Pioneer 3-DX that speaks ARCOS, for ARIA programs, p2os and the `Pioneer` driver:
# it listens on 127.0.0.1:8101 as MobileSim does, and on a pseudo-terminal linked at
# /tmp/zccm-pioneer for clients of the serial path. Its time is the wall clock, as a real
# robot's and MobileSim's: a SIP every 100 ms, commands read at the start of its next 10 ms
# cycle (`--set robot.cycle=0.1`: 100 ms steps, as Stage, MobileSim and AMRISim take them).
# `zccm launch deployments/arcos_sim.yaml`, and connect.
name: arcos-sim
instances:
  robot:
    type: ArcosSim
    attributes: {listen: tcp/127.0.0.1:8101, serial: /tmp/zccm-pioneer}
