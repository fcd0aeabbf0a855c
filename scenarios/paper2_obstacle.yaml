# Paper 2: static obstacle avoidance with the passenger car at 10 m/s (MathWorks' obstacle example:
# 3 lanes of 4 m, a 5 x 2 m car as the obstacle in the middle lane at X = 50 m, safe zone
# +-5 m x +-4 m, detected 30 m ahead). The MPC shifts its reference to the adjacent lane and keeps
# the car's body out of the safe zone with a soft lateral constraint; the clearance is recorded.
#   cosim run scenarios/paper2_obstacle.yaml --out out/paper2_obstacle --plot
kind: run
name: paper2_obstacle
description: Lateral MPC, passenger car at 10 m/s, static obstacle in the lane, through StepperActuator -> BicycleLateral
time: {start: 0.0, stop: 20.0, step: 0.01}        # the obstacle is passed at 5 s (10 m/s); settled after
algorithm: gauss-seidel

participants:
  mpc:
    controller: lateral_mpc
    parameters: {parameter_set: passenger_car, scenario: obstacle, lanes: 3, start_lane: 1,
                 obstacle_X: 50.0, obstacle_length: 5.0, obstacle_width: 2.0, safe_zone_half_length: 5.0,
                 safe_zone_half_width: 4.0, detection_distance: 30.0}
  actuator:
    fmu: ../fmus/build/StepperActuator.fmu
    role: steering_actuator
    # quantum 2.45e-4 rad, up to 1.23 rad/s: 2.5 x the MPC's rate bound (a slower stepper lags the command
    # and the loop rings; docs/lateral-mpc.md, section 11)
    parameters: {gear_ratio: 16.0, microsteps: 8, max_step_rate: 5000.0}
  plant:
    fmu: ../fmus/build/BicycleLateral.fmu
    role: lateral_plant
    parameters: {vx: 10.0}                          # passenger-car defaults of the FMU
  monitor:                                          # the clearance at every 10 ms step (mpc.clearance: every 0.1 s)
    controller: obstacle_clearance
    parameters: {sample_period: 0.01, obstacle_X: 50.0, obstacle_Y: 0.0, obstacle_length: 5.0, obstacle_width: 2.0,
                 car_length: 5.0, car_width: 2.0}
  speed:
    source:
      vx: {profile: constant, value: 10.0, unit: m/s, description: forward speed (equal to plant.vx)}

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
  - {from: plant.X, to: monitor.X}
  - {from: plant.Y, to: monitor.Y}
  - {from: plant.psi, to: monitor.psi}

record: [plant.X, plant.Y, plant.y, plant.psi, plant.psidot, mpc.delta_cmd, mpc.ddelta, actuator.delta,
         mpc.y_ref, mpc.psi_ref, mpc.clearance, mpc.clearance_min, monitor.clearance, mpc.slack, mpc.d_delta, mpc.d_psi,
         mpc.solve_time, mpc.iterations, mpc.status, mpc.fallback]
metrics: {kind: lateral}
output: {dir: out/paper2_obstacle, format: [csv]}
