# The Pioneer driver alone, for the first moves of a real robot with its wheels off the floor
# (docs/pioneer.md): launch it on the robot's laptop, then from any host of the domain
#   zccm echo pioneer.status --count 1        # battery, motors enabled, stalls
#   zccm pub pioneer.command '{"stamp": 0, "u1": 0.1, "u2": 0.0, "duration": 1.0, "seq": 1}'
#   zccm echo pioneer.motion_done --count 1   # the move is made and the wheels still
#   zccm echo pioneer.pose --count 1          # the odometry: 100 mm further
# Against MobileSim or AMRISim: --set pioneer.address=tcp/127.0.0.1:8101.
name: pioneer-check
instances:
  pioneer:
    type: Pioneer
    attributes:
      address: serial:///dev/ttyUSB0?baud=9600
      baud_after_connect: 38400
      robot_class: Pioneer
connections: []
