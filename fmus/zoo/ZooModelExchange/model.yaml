# Conformance zoo: a Model Exchange only FMU (no CoSimulation element), as many tools export by
# default: a damped oscillator driven by an input force, with settable initial states.
name: ZooModelExchange
description: >-
  Conformance zoo: Model Exchange only; a damped oscillator x' = v, v' = -k x - c v + F driven by
  the input F (test FMU, not a plant).
kind: continuous
interfaces: [model_exchange]
integrator: {method: rk4, step: 1.0e-3, vr: 30}
default_experiment: {start_time: 0, stop_time: 10, step_size: 0.05}

variables:
  - {name: F, vr: 1, causality: input, start: 0, unit: "1", description: Force}
  - {name: x, vr: 2, causality: output, initial: exact, start: 1, unit: "1", depends: [x], description: Position (state)}
  - {name: v, vr: 3, causality: output, initial: exact, start: 0, unit: "1", depends: [v], description: Velocity (state)}
  - {name: a, vr: 4, causality: output, unit: "1", depends: [x, v, F], uses: [k, c], description: Acceleration (feedthrough from F)}
  - {name: der(x), vr: 5, causality: local, derivative_of: x, unit: "1", depends: [v], description: Derivative of x}
  - {name: der(v), vr: 6, causality: local, derivative_of: v, unit: "1", depends: [x, v, F], uses: [k, c], description: Derivative of v}
  - {name: k, vr: 10, causality: parameter, start: 4, unit: "1", min: 0, description: Stiffness}
  - {name: c, vr: 11, causality: parameter, start: 0.4, unit: "1", min: 0, description: Damping}
