# Toyota Prius (paper Table I) — every parameter of hev_sim.model.params.PriusParams at its default.
# Loaded by hev_sim.model.params.load_prius(path); a file may list only the fields it changes.
# Field meanings, units and citations: docstrings in hev_sim/model/{vehicle_body,planetary_gear,engine,
# motor_generator,battery,params}.py and docs/model.md. tests/test_sim_model.py checks that this
# file equals prius(); after changing a default, dump configtools.to_dict(prius()) here again.
prius:
  body:
    mass_kg: 1449.0
    rolling_coeff: 0.013
    drag_coeff: 0.26
    frontal_area_m2: 2.23
    wheel_radius_m: 0.287
    air_density_kg_m3: 1.2
    gravity_mps2: 9.81
  gear:
    teeth_ring: 78
    teeth_sun: 30
    final_drive_ratio: 3.93
  engine:
    power_max_w: 56000.0
    torque_max_nm: 120.0
    speed_idle_rad_s: 104.71975511965977
    speed_max_rad_s: 523.5987755982989
    speed_torque_peak_rad_s: 418.87902047863906
    torque_low_speed_drop: 0.35
    power_on_min_w: 500.0
    fuel_lhv_j_g: 42600.0
    bsfc_best_g_kwh: 224.0
    speed_best_rad_s: 366.51914291880917
    indicated_eff_speed_curv: 0.25
    indicated_eff_floor_rel: 0.3
    friction_torque_0_nm: 8.0
    friction_torque_quad_nm_s2: 6.0e-05
    map_speed_points: 101
    map_torque_points: 61
    map_torque_headroom: 1.05
    line_power_step_w: 250.0
    line_speed_step_rad_s: 1.0
    fuel_map_csv: ''
    fuel_map_quantity: fuel_rate_g_s
    torque_max_csv: ''
    optimal_line_csv: ''
  mg1:
    power_max_w: 37800.0
    torque_max_nm: 75.0
    speed_max_rad_s: 1047.1975511965977
    eff_peak: 0.9
    eff_floor: 0.05
    loss_copper_frac: 1.0
    loss_iron_frac: 0.12
    loss_mech_frac: 0.05
    loss_const_frac: 0.002
    loss_field_weakening_frac: 0.3
    map_speed_points: 61
    map_torque_points: 41
    eff_map_csv: ''
    torque_max_csv: ''
  mg2:
    power_max_w: 50000.0
    torque_max_nm: 400.0
    speed_max_rad_s: 628.3185307179587
    eff_peak: 0.94
    eff_floor: 0.05
    loss_copper_frac: 1.0
    loss_iron_frac: 0.12
    loss_mech_frac: 0.05
    loss_const_frac: 0.002
    loss_field_weakening_frac: 0.3
    map_speed_points: 61
    map_torque_points: 41
    eff_map_csv: ''
    torque_max_csv: ''
  battery:
    capacity_ah: 6.5
    n_cells: 168
    cell_voltage_nom_v: 1.2
    cell_ocv_slope_v: 0.12
    cell_ocv_full_rise_v: 0.14
    cell_ocv_full_width: 0.12
    cell_ocv_empty_drop_v: 0.12
    cell_ocv_empty_width: 0.08
    resistance_dis_ohm: 0.4
    resistance_chg_ohm: 0.42
    resistance_low_soc_rise: 0.8
    resistance_soc_width: 0.1
    resistance_high_soc_rise_chg: 0.8
    power_dis_max_w: 21000.0
    power_chg_max_w: 21000.0
    current_dis_max_a: 150.0
    current_chg_max_a: 120.0
    coulombic_eff_chg: 1.0
    soc_min: 0.3
    soc_max: 0.8
    table_points: 101
    table_csv: ''
  engine_off_when_braking: true
  projection_iterations: 3
