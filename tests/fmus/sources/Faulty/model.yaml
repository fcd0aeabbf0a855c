# A deliberately faulty plant on the project's C framework, for the orchestrator's error tests.
# y integrates u. From fail_at on, doStep returns fmi2Error / fmi3Error (model_check); from nan_at
# on, y is NaN; from abort_at on, doStep calls abort() and kills the process; from segfault_at on it
# writes through a NULL pointer, from exit_at on it calls exit(3), from hang_at on it never returns
# (it waits in pause()); FMI 3.0 getFloat64 of the array arr writes `overrun` values past the end of
# the request. Off by default.
name: Faulty
description: >-
  Integrator y' = u that fails on purpose: doStep returns Error from t = fail_at, the output is
  NaN from t = nan_at, doStep calls abort() from t = abort_at (test FMU; not a plant).
kind: discrete
check_hook: true
fault_hook: true
default_experiment: {start_time: 0, stop_time: 10, step_size: 0.1}

variables:
  - {name: u, vr: 1, causality: input, start: 0, unit: "1", description: Integrated input}
  - name: y
    vr: 10
    causality: output
    variability: discrete
    unit: "1"
    description: Integral of u (NaN from nan_at on)
    depends: []
    uses: []
  - {name: fail_at, vr: 20, causality: parameter, start: 1.0e+300, unit: s, description: doStep returns Error from this time on}
  - {name: nan_at, vr: 21, causality: parameter, start: 1.0e+300, unit: s, description: the output is NaN from this time on}
  - {name: abort_at, vr: 22, causality: parameter, start: 1.0e+300, unit: s, description: doStep calls abort() from this time on}
  - {name: segfault_at, vr: 24, causality: parameter, start: 1.0e+300, unit: s, description: doStep writes through a NULL pointer from this time on}
  - {name: exit_at, vr: 25, causality: parameter, start: 1.0e+300, unit: s, description: doStep calls exit(3) from this time on}
  - {name: hang_at, vr: 26, causality: parameter, start: 1.0e+300, unit: s, description: doStep never returns from this time on}
  - {name: integral, vr: 40, causality: local, variability: discrete, unit: "1", description: Integral of u}
  - {name: arr, vr: 11, causality: output, variability: discrete, dimensions: [3], fmi_versions: [3], depends: [], description: "[1, 2, 3] times the integral of u"}
  - {name: overrun, vr: 23, causality: parameter, type: Int32, start: 0, description: "getFloat64 of arr writes this many values past the end (FMI 3.0)"}
