# Conformance zoo: the model asks to end the simulation at terminate_at (a time event), in Model
# Exchange (terminateSimulation) and Co-Simulation (FMI 2.0: doStep returns Discard and
# fmi2Terminated is true; FMI 3.0: terminateSimulation = true).
name: ZooTerminate
description: >-
  Conformance zoo: x' = 1 that asks the importer to terminate the simulation at t = terminate_at
  (test FMU, not a plant).
kind: continuous
integrator: {method: rk4, step: 1.0e-3, vr: 30}
default_experiment: {start_time: 0, stop_time: 2, step_size: 0.1}
event_update_hook: true

variables:
  - {name: x, vr: 1, causality: output, initial: exact, start: 0, unit: s, depends: [x], description: Time since start (state)}
  - {name: der(x), vr: 2, causality: local, derivative_of: x, unit: "1", depends: [], description: Derivative of x}
  - {name: terminate_at, vr: 10, causality: parameter, start: 0.5, unit: s, description: When the model asks to terminate}
