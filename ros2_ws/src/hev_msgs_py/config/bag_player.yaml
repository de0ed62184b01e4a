# bag_player parameters (ros2 run hev_msgs_py bag_player --ros-args --params-file <this>).
# One line per field of hev_msgs_py.nodes.bag_player.PlayerConfig; all read-only.
bag_player:
  ros__parameters:
    # Bag directory (or .mcap file) to play.
    bag_path: bags/run
    # Playback speed factor (2 = twice as fast as recorded).
    rate: 1.0
    # Publish /clock with the record time before each message.
    clock: true
    # Publish recorded absolute names relative to the node namespace (globals stay absolute).
    relative: true
    # Before playing, wait until every played topic has this many subscribers.
    wait_subscribers: 0
    # Longest wait for subscribers [s]; then play anyway (logged).
    wait_timeout_s: 10.0
    # Pause after the subscriber wait, before the first message [s].
    delay_s: 0.0
    # Keep the node alive this long after the last message so reliable topics deliver [s].
    linger_s: 0.5
    # Play a bag a killed recorder left unfinished: its readable messages (bag_recover).
    recover: false
