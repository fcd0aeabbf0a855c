# Conformance zoo: the Van der Pol oscillator with a fixed-step solver, the oscillator of the
# Reference-FMUs' VanDerPol -> Feedthrough pair that the C++ masters are benchmarked with
# (bench/orchestrator_overhead.py connects x0 to ZooTypes' real_in, a feedthrough of every type).
name: ZooVanDerPol
description: >-
  Conformance zoo: the Van der Pol oscillator x0' = x1, x1' = mu (1 - x0^2) x1 - x0 + u (u a forcing input, 0 by default), integrated
  by doStep with fixed-step RK4 (test FMU, not a plant).
kind: continuous
fmi_versions: [2, 3]
integrator: {method: rk4, step: 0.01, vr: 30}
default_experiment: {start_time: 0, stop_time: 20, step_size: 0.01}

variables:
  - {name: x0, vr: 1, causality: output, initial: exact, start: 2, unit: "1", depends: [x0], description: Position (state)}
  - {name: x1, vr: 2, causality: output, initial: exact, start: 0, unit: "1", depends: [x1], description: Velocity (state)}
  - {name: der(x0), vr: 3, causality: local, derivative_of: x0, unit: "1", depends: [x1], description: Derivative of x0}
  - {name: der(x1), vr: 4, causality: local, derivative_of: x1, unit: "1", depends: [x0, x1, u], uses: [mu], description: Derivative of x1}
  - {name: u, vr: 5, causality: input, start: 0, unit: "1", description: Forcing}
  - {name: mu, vr: 10, causality: parameter, start: 1, unit: "1", min: 0, description: Damping}
