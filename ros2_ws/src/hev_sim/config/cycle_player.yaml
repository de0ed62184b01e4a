# ROS 2 parameter file of cycle_player (generated from hev_sim.nodes.core.CyclePlayerConfig;
# each comment is the field's docstring). Use: cycle_player --ros-args --params-file config/cycle_player.yaml
/**:
  ros__parameters:
    # Built-in cycle name (NEDC, UDDS, ...), a CSV file, or an MCAP bag (file or rosbag2 folder).
    cycle: NEDC
    # Speed topic (geometry_msgs/TwistStamped, linear.x m/s) read when `cycle` is a bag.
    bag_topic: cycle/speed_ref
    # Acceleration topic (AccelStamped) read from a bag; missing → differentiate the speeds.
    bag_accel_topic: cycle/accel_ref
    # lockstep: stream references ahead, the sim paces itself; realtime: one reference per dt/rate.
    mode: lockstep
    # Real-time factor (cycle seconds per wall second); realtime mode only.
    rate: 1.0
    # Number of episodes to play the cycle; 0 plays forever.
    loops: 1
    # Lock-step flow control: steps published ahead of the sim (keep below the QoS depth, 10).
    window: 8
    # Wait this long for a vehicle_sim subscriber before playing; then play anyway.
    start_timeout_s: 30.0
