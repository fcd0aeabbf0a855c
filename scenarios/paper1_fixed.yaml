# Paper 1 (road-condition-adaptive longitudinal MPC), fixed-weight baseline, over the 100 s road of
# docs/longitudinal-mpc.md: every row of Tables I and II is visited (road profile: paper1_road.csv).
#   cosim run scenarios/paper1_fixed.yaml --out out/paper1_fixed
#   cosim compare scenarios/paper1_compare.yaml --out out/paper1      (figure + metrics table)
kind: run
name: paper1_fixed
description: Fixed-weight baseline (W = 0.25 each) of the same MPC, driving the VehicleLongitudinal FMU
time: {start: 0.0, stop: 100.0, step: 0.1}
algorithm: gauss-seidel

participants:
  plant:
    fmu: ../fmus/build/VehicleLongitudinal.fmu     # swap for a higher-fidelity plant here
    role: longitudinal_plant
    parameters: {v0: 20.0}
  mpc:
    controller: longitudinal_mpc
    parameters: {weights: fixed, W: [0.25, 0.25, 0.25, 0.25], sample_period: 0.1, ny: 20, nu: 5}
  road:
    source:
      theta: {profile: csv, file: paper1_road.csv, column: theta_deg, interpolation: linear, unit: deg}
      s: {profile: csv, file: paper1_road.csv, column: s, interpolation: step, unit: "1"}
      v_ref: {profile: csv, file: paper1_road.csv, column: v_ref, interpolation: step, unit: m/s}

connections:
  - {from: plant.v, to: mpc.v}
  - {from: road.v_ref, to: mpc.v_ref}
  - {from: road.theta, to: mpc.theta, convert: auto}     # deg -> rad
  - {from: road.s, to: mpc.s}
  - {from: mpc.u, to: plant.u}
  - {from: road.theta, to: plant.theta, convert: auto}   # deg -> rad
  - {from: road.s, to: plant.s}

record: [plant.v, plant.a, plant.x, mpc.u, mpc.du, mpc.v_ref, mpc.theta, mpc.s,
         mpc.W1, mpc.W2, mpc.W3, mpc.W4, mpc.J, mpc.solve_time, mpc.iterations, mpc.status, mpc.fallback]
metrics: {kind: longitudinal}
output: {dir: out/paper1_fixed, format: [csv]}
