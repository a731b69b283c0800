# A container that hangs while it imports the plan's components.
name: stuck
instances:
  idle: {type: "stuck_components:Idle"}
