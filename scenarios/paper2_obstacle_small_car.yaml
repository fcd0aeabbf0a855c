# Paper 2's obstacle avoidance with the small (F1TENTH-like) car at 3 m/s (--set plant.vx=1 --set speed.vx=1
# for 1 m/s): MathWorks' obstacle setup scaled to the car: 3 lanes of 1 m, a car-sized 0.55 x 0.30 m
# obstacle in the middle lane at X = 12 m, safe zone +-0.55 m x +-1 m (half sizes: the obstacle's length
# and the lane width, as MathWorks' +-5 m x +-4 m for a 5 m car on 4 m lanes), detected 7 m ahead.
#   cosim run scenarios/paper2_obstacle_small_car.yaml --out out/paper2_obstacle_small_car --plot
kind: run
name: paper2_obstacle_small_car
description: Lateral MPC, small car at 3 m/s, static obstacle in the lane, through StepperActuator -> BicycleLateral
time: {start: 0.0, stop: 20.0, step: 0.01}        # 20 s: at 1 m/s the car passes the obstacle at 12 s
algorithm: gauss-seidel

participants:
  mpc:
    controller: lateral_mpc
    parameters: {parameter_set: small_car, scenario: obstacle, lanes: 3, start_lane: 1,
                 obstacle_X: 12.0, obstacle_length: 0.55, obstacle_width: 0.30, safe_zone_half_length: 0.55,
                 safe_zone_half_width: 1.0, detection_distance: 7.0}
  actuator:
    fmu: ../fmus/build/StepperActuator.fmu
    role: steering_actuator
    parameters: {gear_ratio: 4.0, microsteps: 8, max_step_rate: 2000.0}   # quantum 9.8e-4 rad, up to 1.96 rad/s
  plant:
    fmu: ../fmus/build/BicycleLateral.fmu
    role: lateral_plant
    parameters: {vx: 3.0, m: 3.74, Iz: 0.04712, lf: 0.15875, lr: 0.17145, Cf: 47.0, Cr: 50.5}
  monitor:                                          # the clearance at every 10 ms step (mpc.clearance: every 0.1 s)
    controller: obstacle_clearance
    parameters: {sample_period: 0.01, obstacle_X: 12.0, obstacle_Y: 0.0, obstacle_length: 0.55, obstacle_width: 0.30,
                 car_length: 0.55, car_width: 0.30}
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
  - {from: plant.X, to: monitor.X}
  - {from: plant.Y, to: monitor.Y}
  - {from: plant.psi, to: monitor.psi}

record: [plant.X, plant.Y, plant.y, plant.psi, plant.psidot, mpc.delta_cmd, mpc.ddelta, actuator.delta,
         mpc.y_ref, mpc.psi_ref, mpc.clearance, mpc.clearance_min, monitor.clearance, mpc.slack, mpc.d_delta,
         mpc.d_psi, mpc.solve_time, mpc.iterations, mpc.status, mpc.fallback]
metrics: {kind: lateral}
output: {dir: out/paper2_obstacle_small_car, format: [csv]}
