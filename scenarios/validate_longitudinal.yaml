# Validation suite: the paper-1 MPC (adaptive and fixed weights) against both longitudinal plants,
# mass +-20 % and the road friction, over the 100 s road of paper1_road.csv. 60 runs.
#   cosim validate scenarios/validate_longitudinal.yaml --out out/validate_longitudinal
# The point-mass plant has no friction input: its "road friction" axis is k_beta, the slip gain of
# the rolling-resistance factor beta(s). The wheel plant (one line swapped) computes its own slip,
# which the MPC then reads from plant.slip instead of the road profile; its friction axis is mu.
kind: suite
name: validate_longitudinal
description: Longitudinal MPC, adaptive vs fixed weights, over plants, masses and road friction
base: paper1_adaptive.yaml
matrix:
  - plant: [{label: point_mass}]
    controller: &controllers
      - {label: adaptive, set: {mpc.weights: adaptive}}
      - {label: fixed, set: {mpc.weights: fixed}}
    mass: &masses {parameter: plant.m, range: {start: 1200, stop: 1800, num: 5}}
    friction: {parameter: plant.k_beta, values: [1.0, 2.0, 3.0]}
  - plant:
      - label: wheel
        fmu: {plant: ../fmus/build/VehicleLongitudinalWheel.fmu}
        connect: [{from: plant.slip, to: mpc.s}]
    controller: *controllers
    mass: *masses
    friction: {parameter: plant.mu, values: [1.0, 0.6, 0.35]}
criteria:
  - {name: tracking_max, expr: "max(abs(plant.v - mpc.v_ref)) < 9.0", after: 1.0}
  - {name: tracking_rms, expr: "rms(plant.v - mpc.v_ref) < 2.5", after: 1.0}
  - {name: final_error, expr: "final(abs(plant.v - mpc.v_ref)) < 1.5"}
  - {name: u_upper, expr: "max(mpc.u) <= 3.0"}
  - {name: u_lower, expr: "min(mpc.u) >= -4.0"}
  - {name: no_fallback, expr: "max(mpc.fallback) < 0.5"}
  - {name: solver_converges, expr: "max(mpc.iterations) < 4000"}   # never at max_iter (deterministic, unlike a time)
