# Conformance zoo: direct feedthrough, for algebraic loops. y1 = k u1 + c depends on u1 at the same
# instant, y2 = u2 on u2, z integrates y1 over the steps (a discrete state, no feedthrough). Two
# instances connected y1 -> u1 both ways form a true algebraic loop with the fixed point
# y1a = (ka cb + ca) / (1 - ka kb); connected y1 -> u1 and y2 -> u2 crosswise they form no loop.
name: ZooFeedthrough
description: >-
  Conformance zoo: y1 = k u1 + c and y2 = u2 (direct feedthrough), z = integral of y1 over the
  communication steps (test FMU, not a plant).
kind: discrete
fmi_versions: [2, 3]
default_experiment: {start_time: 0, stop_time: 1, step_size: 0.1}

variables:
  - {name: u1, vr: 1, causality: input, start: 0, unit: "1", description: Input of y1}
  - {name: u2, vr: 2, causality: input, start: 0, unit: "1", description: Input of y2}
  - {name: y1, vr: 10, causality: output, variability: discrete, unit: "1", depends: [u1], uses: [k, c], description: k u1 + c}
  - {name: y2, vr: 11, causality: output, variability: discrete, unit: "1", depends: [u2], description: u2}
  - {name: z, vr: 12, causality: output, variability: discrete, unit: "1", depends: [], description: Sum of h y1 over the steps taken}
  - {name: k, vr: 20, causality: parameter, start: 0.5, unit: "1", description: Gain of y1}
  - {name: c, vr: 21, causality: parameter, start: 1, unit: "1", description: Offset of y1}
  - {name: integral, vr: 30, causality: local, variability: discrete, unit: "1", description: Sum of h y1}
