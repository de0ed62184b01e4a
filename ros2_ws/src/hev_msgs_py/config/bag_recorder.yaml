# bag_recorder parameters (ros2 run hev_msgs_py bag_recorder --ros-args --params-file <this>).
# One line per field of hev_msgs_py.nodes.bag_recorder.RecorderConfig; all read-only.
bag_recorder:
  ros__parameters:
    # Bag directory to create (must not exist yet).
    bag_path: bags/run
    # Topics to record (relative names resolve in the node namespace); empty = all seen.
    topics: [cycle/speed_ref, cycle/accel_ref, vehicle/speed, vehicle/accel, vehicle/battery,
             vehicle/energy, vehicle/step, ems/engine_cmd, episode/events, /clock]
    # How often to look for new publishers [s].
    discovery_period_s: 0.1
    # Subscription queue depth (keep-last) per topic.
    queue_depth: 1000
    # Flush the pending MCAP chunk this often [s] (wall time): the most a SIGKILL loses.
    chunk_max_s: 1.0
