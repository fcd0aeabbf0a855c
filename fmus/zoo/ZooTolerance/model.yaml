# Conformance zoo: an internal adaptive solver (Dormand-Prince 5(4)) whose result depends on the
# tolerance the importer passes (setupExperiment / enterInitializationMode; DefaultExperiment
# tolerance otherwise), and settable initial states (x0, x1 are outputs with initial = exact).
name: ZooTolerance
description: >-
  Conformance zoo: the Van der Pol oscillator x0' = x1, x1' = mu (1 - x0^2) x1 - x0, integrated
  by doStep with an adaptive Dormand-Prince 5(4) solver at the experiment's tolerance (test FMU).
kind: continuous
interfaces: [co_simulation]
integrator: {method: rk45, step: 0.1, vr: 30}
default_experiment: {start_time: 0, stop_time: 20, step_size: 0.1, tolerance: 1.0e-4}

variables:
  - {name: x0, vr: 1, causality: output, initial: exact, start: 2, unit: "1", depends: [x0], description: Position (state)}
  - {name: x1, vr: 2, causality: output, initial: exact, start: 0, unit: "1", depends: [x1], description: Velocity (state)}
  - {name: der(x0), vr: 3, causality: local, derivative_of: x0, unit: "1", depends: [x1], description: Derivative of x0}
  - {name: der(x1), vr: 4, causality: local, derivative_of: x1, unit: "1", depends: [x0, x1], uses: [mu], description: Derivative of x1}
  - {name: mu, vr: 10, causality: parameter, start: 5, unit: "1", min: 0, description: Damping}
