# A two-host domain, here both on loopback: run `zccm node robot --domain THIS` and
# `zccm node station --domain THIS`, then `zccm launch PLAN --domain THIS` from anywhere.
# On real hosts, replace 127.0.0.1 with each host's address.
mode: peer
nodes:
  robot:
    listen: [tcp/127.0.0.1:7451]
  station:
    listen: [tcp/127.0.0.1:7452]
    connect: [tcp/127.0.0.1:7451]
