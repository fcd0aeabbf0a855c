# The robustness envelope of the lateral MPC (docs/lateral-mpc.md, "Adaptive stiffness"): the plant's
# front and rear cornering stiffness each at -30 %, 0 and +30 % of the controller's nominal model (all
# nine corners), the passenger car at 10 and 20 m/s and the small car at 1 and 3 m/s, lane change and
# obstacle, on both lateral plants (the linear bicycle and its Pacejka twin), all through the stepper
# actuator: 144 runs. The controller estimates the stiffness while it drives (adaptation: stiffness).
#   cosim validate scenarios/validate_lateral_robust.yaml --out out/validate_lateral_robust --workers 2
# The fixed-model controller on the same envelope (the reason the adaptive one exists, docs/lateral-mpc.md):
#   cosim validate scenarios/validate_lateral_robust.yaml --out out/robust_fixed --set mpc.adaptation=none
# At 20 m/s MathWorks' obstacle scene is scaled in time: the obstacle at X = 100 m, detected 60 m ahead
# (2 s straight, then 3 s to the obstacle, as at 10 m/s); with X = 50 m and 30 m the avoidance asks more
# of the Pacejka tyres than they give, at the nominal stiffness too (docs/lateral-mpc.md).
kind: suite
name: validate_lateral_robust
description: Lateral MPC (adaptive stiffness) over the +-30 % stiffness corners, four speeds, two manoeuvres, two plants
base: paper2_lane_change_car.yaml
matrix:
  - car: [{label: car}]
    manoeuvre: [{label: lane_change, run: paper2_lane_change_car.yaml}]
    plant: &car_plants
      - {label: linear}
      - {label: pacejka, fmu: {plant: ../fmus/build/BicycleNonlinear.fmu}}
    speed:
      - {label: "10", set: {plant.vx: 10.0, speed.vx: 10.0, mpc.adaptation: stiffness}}
      - {label: "20", set: {plant.vx: 20.0, speed.vx: 20.0, mpc.adaptation: stiffness}}
    stiffness: &car_corners
      - {label: "0.7/0.7", set: {plant.Cf: 13300.0, plant.Cr: 23100.0}}
      - {label: "0.7/1", set: {plant.Cf: 13300.0, plant.Cr: 33000.0}}
      - {label: "0.7/1.3", set: {plant.Cf: 13300.0, plant.Cr: 42900.0}}
      - {label: "1/0.7", set: {plant.Cf: 19000.0, plant.Cr: 23100.0}}
      - {label: "1/1", set: {plant.Cf: 19000.0, plant.Cr: 33000.0}}
      - {label: "1/1.3", set: {plant.Cf: 19000.0, plant.Cr: 42900.0}}
      - {label: "1.3/0.7", set: {plant.Cf: 24700.0, plant.Cr: 23100.0}}
      - {label: "1.3/1", set: {plant.Cf: 24700.0, plant.Cr: 33000.0}}
      - {label: "1.3/1.3", set: {plant.Cf: 24700.0, plant.Cr: 42900.0}}
  - car: [{label: car}]
    manoeuvre: [{label: obstacle, run: paper2_obstacle.yaml}]
    plant: *car_plants
    speed:
      - {label: "10", set: {plant.vx: 10.0, speed.vx: 10.0, mpc.adaptation: stiffness}}
      - label: "20"
        set: {plant.vx: 20.0, speed.vx: 20.0, mpc.adaptation: stiffness, mpc.obstacle_X: 100.0, monitor.obstacle_X: 100.0,
              mpc.detection_distance: 60.0}
    stiffness: *car_corners
  - car: [{label: small_car}]
    manoeuvre: [{label: lane_change}]
    plant: &small_car_plants
      - {label: linear}
      - label: pacejka
        fmu: {plant: ../fmus/build/BicycleNonlinear.fmu}
        set: {plant.m: 3.74, plant.Iz: 0.04712, plant.lf: 0.15875, plant.lr: 0.17145}
    speed:                        # the run file of each speed: the 1 m/s manoeuvre takes longer
      - {label: "1", run: paper2_lane_change_1ms.yaml, set: {mpc.adaptation: stiffness}}
      - {label: "3", run: paper2_lane_change_3ms.yaml, set: {mpc.adaptation: stiffness}}
    stiffness: &small_car_corners
      - {label: "0.7/0.7", set: {plant.Cf: 32.9, plant.Cr: 35.35}}
      - {label: "0.7/1", set: {plant.Cf: 32.9, plant.Cr: 50.5}}
      - {label: "0.7/1.3", set: {plant.Cf: 32.9, plant.Cr: 65.65}}
      - {label: "1/0.7", set: {plant.Cf: 47.0, plant.Cr: 35.35}}
      - {label: "1/1", set: {plant.Cf: 47.0, plant.Cr: 50.5}}
      - {label: "1/1.3", set: {plant.Cf: 47.0, plant.Cr: 65.65}}
      - {label: "1.3/0.7", set: {plant.Cf: 61.1, plant.Cr: 35.35}}
      - {label: "1.3/1", set: {plant.Cf: 61.1, plant.Cr: 50.5}}
      - {label: "1.3/1.3", set: {plant.Cf: 61.1, plant.Cr: 65.65}}
  - car: [{label: small_car}]
    manoeuvre: [{label: obstacle, run: paper2_obstacle_small_car.yaml}]
    plant: *small_car_plants
    speed:
      - {label: "1", set: {plant.vx: 1.0, speed.vx: 1.0, mpc.adaptation: stiffness}}
      - {label: "3", set: {plant.vx: 3.0, speed.vx: 3.0, mpc.adaptation: stiffness}}
    stiffness: *small_car_corners
criteria:
  - {name: final_error, expr: "final(abs(plant.Y - mpc.y_ref)) < 0.05"}
  - {name: settled_error, expr: "max(abs(plant.Y - mpc.y_ref)) < 0.05", last: 5.0}
  # |steering rate| < 0.05 rad/s: the increment per 0.1 s sample below 0.005 rad
  - {name: settled_steering, expr: "max(abs(mpc.ddelta)) < 0.005", last: 5.0}
  - {name: no_fallback, expr: "max(mpc.fallback) < 0.5"}
  # the body never touches the obstacle, at every 10 ms plant sample (the monitor participant)
  - {name: clearance, expr: "min(monitor.clearance) > 0.0", only: {manoeuvre: obstacle}}
