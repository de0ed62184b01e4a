"""The vehicle model: one module per component, the powertrain that composes them, the maps
they read and the fuel accounting of their outputs (no cycles, no env, no ROS)."""
