# Paper 2, small car: the fixed-model lateral MPC (linearised at vx_lin = 1 m/s) against the
# speed-scheduled one (re-linearised at the current speed every step) at 1 and 3 m/s, through the
# stepper actuator and the BicycleLateral FMU. Paper 2 reports that its controller fails at 3 m/s.
#   cosim compare scenarios/paper2_compare_small_car.yaml --out out/paper2_small_car
kind: comparison
name: paper2_small_car
description: Fixed vs speed-scheduled lateral MPC, small car, 1 and 3 m/s
figure: lateral
reference: scheduled_3ms
runs:
  scheduled_1ms: {run: paper2_lane_change_1ms.yaml, label: "1 m/s, scheduled"}
  fixed_1ms: {run: paper2_lane_change_1ms.yaml, label: "1 m/s, fixed", set: {mpc.scheduling: fixed}}
  scheduled_3ms: {run: paper2_lane_change_3ms.yaml, label: "3 m/s, scheduled"}
  fixed_3ms: {run: paper2_lane_change_3ms.yaml, label: "3 m/s, fixed", set: {mpc.scheduling: fixed}}
