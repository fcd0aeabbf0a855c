# Paper 2, passenger car: the fixed-model lateral MPC (linearised at vx_lin = 1 m/s) against the
# speed-scheduled one at 10 and 20 m/s, through the stepper actuator and the BicycleLateral FMU.
# The fixed model is wrong by an order of magnitude in speed here: those runs leave the road and
# the controller gives up; the table keeps them, with the time they failed.
#   cosim compare scenarios/paper2_compare_car.yaml --out out/paper2_car
kind: comparison
name: paper2_car
description: Fixed vs speed-scheduled lateral MPC, passenger car, 10 and 20 m/s
figure: lateral
reference: scheduled_10ms
runs:
  scheduled_10ms: {run: paper2_lane_change_car.yaml, label: "10 m/s, scheduled"}
  fixed_10ms: {run: paper2_lane_change_car.yaml, label: "10 m/s, fixed", set: {mpc.scheduling: fixed}}
  scheduled_20ms:
    run: paper2_lane_change_car.yaml
    label: "20 m/s, scheduled"
    set: {plant.vx: 20.0, speed.vx: 20.0}
  fixed_20ms:
    run: paper2_lane_change_car.yaml
    label: "20 m/s, fixed"
    set: {plant.vx: 20.0, speed.vx: 20.0, mpc.scheduling: fixed}
