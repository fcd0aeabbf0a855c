# The native lateral MPC of paper 2 (cosim export-controller lateral_mpc OUT.fmu): the Python
# controller controllers/lateral/mpc.py in C. The model, the Kalman gain, the condensed prediction
# and the QP matrices of every operating speed of the export's speed grid are computed at export
# (cosim/export/native_controller.py) into lat_config.h; OSQP's solver is generated from the
# Python controller's own OSQP object. This file is the readable definition of the variables.
name: LateralMPC
description: >-
  Lateral lane-change / obstacle-avoidance MPC (paper 2): every sample_period it picks the
  prediction model of the measured speed from the export's speed grid, estimates the state and
  the disturbances from the measured Y and psi (offset-free Kalman filter), previews the
  lane-change or obstacle reference and the soft lateral bounds along the horizon and solves the
  condensed QP in the steering angles with OSQP (code-generated, warm-started); it applies the
  first planned angle within the rate and angle bounds.
kind: discrete
sampled_outputs: true   # outputs after doStep(t_k, h): the command computed at t_k (cosim records them in the row of t_k)
interfaces: [co_simulation]
check_hook: true
validate_hook: true
release_hook: true
fmu_state: false
once_per_process: true
default_experiment: {start_time: 0, stop_time: 20, step_size: 0.01}
enumerations:
  Scenario: {lane_keep: 1, lane_change: 2, obstacle: 3}
  Transition: {quintic: 1, cosine: 2}
  DeltaSource: {command: 1, measured: 2}

variables:
  # ---- inputs
  - {name: y, vr: 1, causality: input, start: 0, unit: m, description: "integral of the body-frame lateral velocity (not used)"}
  - {name: ydot, vr: 2, causality: input, start: 0, unit: m/s, description: "body-frame lateral velocity (used only without the estimator)"}
  - {name: psi, vr: 3, causality: input, start: 0, unit: rad, description: yaw angle (measured output)}
  - {name: psidot, vr: 4, causality: input, start: 0, unit: rad/s, description: "yaw rate (used only without the estimator)"}
  - {name: X, vr: 5, causality: input, start: 0, unit: m, description: "global X position (reference preview)"}
  - {name: Y, vr: 6, causality: input, start: 0, unit: m, description: "global Y position = lateral position on the road (measured output)"}
  - {name: vx, vr: 7, causality: input, start: 1, unit: m/s, description: "longitudinal speed (> 0)"}
  - {name: delta, vr: 8, causality: input, start: 0, unit: rad, description: "actual road-wheel angle (used only with delta_source: measured)"}

  # ---- outputs: computed at each sample in doStep and held until the next (no feedthrough)
  - {name: delta_cmd, vr: 10, causality: output, variability: discrete, unit: rad, depends: [], description: "commanded road-wheel angle delta_k = delta_{k-1} + ddelta_k"}
  - {name: ddelta, vr: 11, causality: output, variability: discrete, unit: rad, depends: [], description: applied steering increment}
  - {name: y_ref, vr: 12, causality: output, variability: discrete, unit: m, depends: [], description: lateral position reference Y_ref at the current X}
  - {name: psi_ref, vr: 13, causality: output, variability: discrete, unit: rad, depends: [], description: heading reference at the current X}
  - {name: clearance, vr: 14, causality: output, variability: discrete, unit: m, start: 1.0e6, depends: [], description: "signed distance body-obstacle now (1e6 without an obstacle)"}
  - {name: clearance_min, vr: 15, causality: output, variability: discrete, unit: m, start: 1.0e6, depends: [], description: "smallest clearance since the start (1e6 without an obstacle)"}
  - {name: slack, vr: 16, causality: output, variability: discrete, unit: m, depends: [], description: slack of the soft lateral constraints in the applied plan}
  - {name: J, vr: 17, causality: output, variability: discrete, unit: "1", depends: [], description: "QP cost at the applied plan, constant included"}
  - {name: solve_time, vr: 18, causality: output, variability: discrete, unit: s, depends: [], description: "wall time of osqp_solve (the Python controller reports OSQP's own solve_time)"}
  - {name: iterations, vr: 19, causality: output, variability: discrete, unit: "1", depends: [], description: OSQP ADMM iterations}
  - {name: status, vr: 20, causality: output, variability: discrete, unit: "1", depends: [], description: "OSQP status value (OSQP 1.x: 1 solved, 2 solved inaccurate, 3 primal infeasible, 7 maximum iterations)"}
  - {name: fallback, vr: 21, causality: output, variability: discrete, unit: "1", depends: [], description: 1 when the shifted previous plan was applied instead of a solution}
  - {name: d_delta, vr: 22, causality: output, variability: discrete, unit: rad, depends: [], description: "estimated steering-bias disturbance (0 if not modelled)"}
  - {name: d_psi, vr: 23, causality: output, variability: discrete, unit: rad, depends: [], description: estimated heading output disturbance}
  - {name: vx_model, vr: 24, causality: output, variability: discrete, unit: m/s, depends: [], description: speed the prediction model is linearised at}

  # ---- parameters: steering
  - {name: delta_initial, vr: 100, causality: parameter, start: 0.0, unit: rad, description: "delta_{k-1} at the first sample"}
  - {name: delta_max, vr: 101, causality: parameter, start: 0.5, unit: rad, greater_than: 0, description: bound of the road-wheel angle}
  - {name: delta_rate_max, vr: 102, causality: parameter, start: 0.5, unit: rad/s, greater_than: 0, description: bound of the steering rate}
  - {name: delta_source, vr: 103, causality: parameter, type: Enumeration, declared_type: DeltaSource, start: command, description: "steering angle the estimator propagates: the last command or the measured input delta"}
  # ---- road and manoeuvre
  - {name: scenario, vr: 110, causality: parameter, type: Enumeration, declared_type: Scenario, start: lane_change, description: "lane_keep, lane_change or obstacle"}
  - {name: transition, vr: 111, causality: parameter, type: Enumeration, declared_type: Transition, start: quintic, description: shape of the lane transitions}
  - {name: lane_width, vr: 112, causality: parameter, start: 4.0, unit: m, greater_than: 0, description: lane width}
  - {name: lanes, vr: 113, causality: parameter, type: Integer, start: 2, min: 1, description: number of lanes}
  - {name: start_lane, vr: 114, causality: parameter, type: Integer, start: 0, min: 0, description: "lane of the car at the start (0 = rightmost; its centre is Y = 0)"}
  - {name: target_lane, vr: 115, causality: parameter, type: Integer, start: 1, min: 0, description: lane of the lane change}
  - {name: lane_change_X_start, vr: 116, causality: parameter, start: 20.0, unit: m, description: X where the lane change starts}
  - {name: lane_change_length, vr: 117, causality: parameter, start: 50.0, unit: m, greater_than: 0, description: length of the lane change along X}
  - {name: obstacle_X, vr: 118, causality: parameter, start: 50.0, unit: m, description: X of the obstacle's centre}
  - {name: obstacle_lane, vr: 119, causality: parameter, type: Integer, start: 0, min: 0, description: lane of the obstacle}
  - {name: obstacle_length, vr: 120, causality: parameter, start: 4.0, unit: m, greater_than: 0, description: obstacle length}
  - {name: obstacle_width, vr: 121, causality: parameter, start: 1.8, unit: m, greater_than: 0, description: obstacle width}
  - {name: safe_zone_half_length, vr: 122, causality: parameter, start: 4.0, unit: m, greater_than: 0, description: "half length of the safe zone (|X - X_obs| <= safe_zone_half_length)"}
  - {name: safe_zone_half_width, vr: 123, causality: parameter, start: 4.0, unit: m, greater_than: 0, description: "half width of the safe zone (|Y - Y_obs| <= safe_zone_half_width)"}
  - {name: detection_distance, vr: 124, causality: parameter, start: 30.0, unit: m, min: 0, description: distance at which the obstacle is detected}
  - {name: min_clearance, vr: 125, causality: parameter, start: 0.5, unit: m, min: 0, description: lateral clearance to the obstacle demanded by the constraint}
  - {name: boundary_margin, vr: 126, causality: parameter, start: 0.0, unit: m, min: 0, description: margin between the body and the road edge}
  - {name: car_length, vr: 127, causality: parameter, start: 4.0, unit: m, greater_than: 0, description: body length (clearance)}
  - {name: car_width, vr: 128, causality: parameter, start: 1.8, unit: m, greater_than: 0, description: body width (constraints and clearance)}
  # ---- solver
  - {name: eps_abs, vr: 140, causality: parameter, start: 1.0e-5, unit: "1", min: 0, description: OSQP absolute tolerance}
  - {name: eps_rel, vr: 141, causality: parameter, start: 1.0e-5, unit: "1", min: 0, description: OSQP relative tolerance}
  - {name: max_iter, vr: 142, causality: parameter, type: Integer, start: 4000, min: 1, description: OSQP maximum ADMM iterations}
  - {name: check_termination, vr: 143, causality: parameter, type: Integer, start: 1, min: 1, description: check OSQP's termination every this many iterations}
  - {name: warm_start, vr: 144, causality: parameter, type: Boolean, start: true, description: warm-start each solve}
  - {name: accept_inaccurate, vr: 145, causality: parameter, type: Boolean, start: false, description: "treat OSQP's 'solved inaccurate' as solved"}
  - {name: max_consecutive_fallbacks, vr: 146, causality: parameter, type: Integer, start: -1, min: -1, description: "failed solves in a row before the FMU stops with an error (-1: Nc)"}
