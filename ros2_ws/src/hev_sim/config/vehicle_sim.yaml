# ROS 2 parameter file of vehicle_sim (generated from hev_sim.nodes.core.VehicleSimConfig;
# each comment is the field's docstring). Use: vehicle_sim --ros-args --params-file config/vehicle_sim.yaml
/**:
  ros__parameters:
    # lockstep: advance when the command for step k arrives; realtime: timer at dt/rate, ZOH.
    mode: lockstep
    # Real-time factor (cycle seconds per wall second); realtime mode only.
    rate: 1.0
    # State of charge at the start of every episode (0-1; paper: SoC_ref 0.6).
    soc_init: 0.6
    # Lock-step: wait this long (wall s) for the command of step k, then apply the fallback.
    cmd_timeout_s: 0.25
    # Step-0 handshake of every episode (wall s): wait this long for the agent to be matched and
    # to answer step 0 (re-sent every cmd_timeout_s); then run on the fallback.
    agent_wait_s: 10.0
    # Fallback when no valid command: constant (fallback_power_eng_w) or hold the last valid one.
    fallback: constant
    # Engine power (W) of the constant fallback; 0 = electric drive, the battery limits still hold.
    fallback_power_eng_w: 0.0
    # Publish /clock (cycle time) so use_sim_time nodes follow the simulation.
    publish_clock: true
    # Lock-step speed: publish vehicle/speed|accel|battery|energy every N steps (1 = every step;
    # episode ends always); vehicle/step, /clock and the command path are unaffected.
    state_topics_every: 1
