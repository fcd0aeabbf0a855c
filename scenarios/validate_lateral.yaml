# Validation suite: the speed-scheduled lateral MPC of paper 2 (passenger car, lane change through
# the stepper actuator), estimating the cornering stiffness while it drives (adaptation: stiffness),
# against both lateral plants, five speeds and the cornering stiffness +-30 % (front and rear
# together). 50 runs.
#   cosim validate scenarios/validate_lateral.yaml --out out/validate_lateral
# The paper's fixed-model controller on the same plants (5 of the 50 runs fail, docs/validation.md):
#   cosim validate scenarios/validate_lateral.yaml --out out/validate_lateral_fixed --set mpc.adaptation=none
# The nonlinear twin (Pacejka tyres) replaces the linear bicycle by changing one line (the FMU).
kind: suite
name: validate_lateral
description: Lateral MPC over plants, speeds and cornering stiffness
base: paper2_lane_change_car.yaml
matrix:
  controller:
    - {label: adaptive, set: {mpc.adaptation: stiffness}}
  plant:
    - {label: linear}
    - {label: nonlinear, fmu: {plant: ../fmus/build/BicycleNonlinear.fmu}}
  speed:
    - {label: "5", set: {plant.vx: 5.0, speed.vx: 5.0}}
    - {label: "10", set: {plant.vx: 10.0, speed.vx: 10.0}}
    - {label: "15", set: {plant.vx: 15.0, speed.vx: 15.0}}
    - {label: "20", set: {plant.vx: 20.0, speed.vx: 20.0}}
    - {label: "25", set: {plant.vx: 25.0, speed.vx: 25.0}}
  stiffness:                      # the plant's Cf, Cr per tyre (the controller keeps the nominal 19000 / 33000)
    - {label: "0.7", set: {plant.Cf: 13300.0, plant.Cr: 23100.0}}
    - {label: "0.85", set: {plant.Cf: 16150.0, plant.Cr: 28050.0}}
    - {label: "1.0", set: {plant.Cf: 19000.0, plant.Cr: 33000.0}}
    - {label: "1.15", set: {plant.Cf: 21850.0, plant.Cr: 37950.0}}
    - {label: "1.3", set: {plant.Cf: 24700.0, plant.Cr: 42900.0}}
criteria:
  - {name: ends_in_lane, expr: "final(abs(plant.Y - mpc.y_ref)) < 0.05"}
  - {name: tracking_max, expr: "max(abs(plant.Y - mpc.y_ref)) < 0.5"}
  - {name: stays_on_road_right, expr: "min(plant.Y) > -1.0"}     # right road edge -2 m, half the car 1 m
  - {name: stays_on_road_left, expr: "max(plant.Y) < 5.0"}       # left road edge 6 m
  - {name: overshoot, expr: "overshoot(plant.Y, target=4.0) < 0.3"}
  - {name: steering_bound, expr: "max(abs(mpc.delta_cmd)) <= 0.5"}
  - {name: no_fallback, expr: "max(mpc.fallback) < 0.5"}
