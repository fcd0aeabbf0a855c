# Demo: the longitudinal point-mass plant FMU under PI speed control over a hilly road.
# Run:  cosim run scenarios/demo_pi_speed.yaml --out out/demo && cosim plot out/demo
kind: run
name: demo_pi_speed
description: >
  PI speed control (with grade feed-forward) of the VehicleLongitudinal FMU over a road that
  climbs to +6 % and descends to -8 %, with a reference-speed step from 15 to 22 m/s at 5 s.
time: {start: 0.0, stop: 60.0, step: 0.1}     # communication step T_s = 0.1 s
algorithm: gauss-seidel

participants:
  plant:
    fmu: ../fmus/build/VehicleLongitudinal.fmu   # swap for a higher-fidelity FMU here
    role: longitudinal_plant
    parameters: {m: 1500.0, v0: 15.0}
  ctrl:
    controller: pi_speed
    parameters: {kp: 0.8, ki: 0.15, u_min: -4.0, u_max: 3.0}
  road:
    source:
      theta:
        profile: piecewise_linear
        unit: rad
        description: road grade angle
        times:  [0, 15, 20, 30, 35, 45, 50, 60]
        values: [0, 0, 0.06, 0.06, -0.08, -0.08, 0, 0]
      s: {profile: constant, value: 0.05, unit: "1", description: slip ratio}
      v_ref:
        profile: step
        unit: m/s
        times: [0, 5]
        values: [15, 22]

connections:
  - {from: plant.v, to: ctrl.v}
  - {from: road.v_ref, to: ctrl.v_ref}
  - {from: road.theta, to: ctrl.theta}
  - {from: ctrl.u, to: plant.u}
  - {from: road.theta, to: plant.theta}
  - {from: road.s, to: plant.s}

record: [plant.v, road.v_ref, plant.a, ctrl.u, plant.x, road.theta]
output: {dir: out/demo_pi_speed, format: [csv]}
