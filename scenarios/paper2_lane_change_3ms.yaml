# Paper 2: lane change from the right to the left lane at 3 m/s with the small (F1TENTH-like) car,
# through the stepper steering actuator. Lane width 1 m; the manoeuvre runs from X = 2 m to 8 m.
#   cosim run scenarios/paper2_lane_change_3ms.yaml --out out/paper2_3ms --plot
kind: run
name: paper2_lane_change_3ms
description: Lateral MPC (speed-scheduled), small car at 3 m/s, lane change through StepperActuator -> BicycleLateral
time: {start: 0.0, stop: 10.0, step: 0.01}        # 10 ms plant/actuator step; the MPC samples at 0.1 s
algorithm: gauss-seidel

participants:
  mpc:
    controller: lateral_mpc
    parameters: {parameter_set: small_car, scenario: lane_change, scheduling: scheduled, sample_period: 0.1}
  actuator:
    fmu: ../fmus/build/StepperActuator.fmu
    role: steering_actuator
    parameters: {gear_ratio: 4.0, microsteps: 8, max_step_rate: 2000.0}   # quantum 9.8e-4 rad, up to 1.96 rad/s
  plant:
    fmu: ../fmus/build/BicycleLateral.fmu            # swap for a higher-fidelity plant here
    role: lateral_plant
    parameters: {vx: 3.0, m: 3.74, Iz: 0.04712, lf: 0.15875, lr: 0.17145, Cf: 47.0, Cr: 50.5}
  speed:
    source:
      vx: {profile: constant, value: 3.0, unit: m/s, description: forward speed (equal to plant.vx)}

connections:
  - {from: plant.y, to: mpc.y}
  - {from: plant.ydot, to: mpc.ydot}
  - {from: plant.psi, to: mpc.psi}
  - {from: plant.psidot, to: mpc.psidot}
  - {from: plant.X, to: mpc.X}
  - {from: plant.Y, to: mpc.Y}
  - {from: speed.vx, to: mpc.vx}
  - {from: actuator.delta, to: mpc.delta}
  - {from: mpc.delta_cmd, to: actuator.delta_cmd}
  - {from: actuator.delta, to: plant.delta}

record: [plant.X, plant.Y, plant.y, plant.psi, plant.psidot, mpc.delta_cmd, mpc.ddelta, actuator.delta,
         mpc.y_ref, mpc.psi_ref, mpc.clearance, mpc.clearance_min, mpc.slack, mpc.d_delta, mpc.d_psi,
         mpc.solve_time, mpc.iterations, mpc.status, mpc.fallback]
metrics: {kind: lateral}
output: {dir: out/paper2_lane_change_3ms, format: [csv]}
