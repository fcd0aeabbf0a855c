# Conformance zoo: state events (the ball hits the ground: the event indicator h crosses 0), a
# time event (a kick upwards at kick_at) and settable initial states (h and v are outputs with
# initial = exact). Model Exchange and Co-Simulation (doStep locates the events itself).
name: ZooBouncingBall
description: >-
  Conformance zoo: a bouncing ball, h' = v, v' = -g; at h = 0 (state event) v becomes -e v, and it
  rests once v < v_min; at t = kick_at (time event) v increases by kick (test FMU, not a plant).
kind: continuous
fmi_versions: [1, 2, 3]
integrator: {method: rk4, step: 1.0e-3, vr: 30}
default_experiment: {start_time: 0, stop_time: 3, step_size: 0.01}
event_indicators: [h]
event_update_hook: true

variables:
  - {name: h, vr: 1, causality: output, initial: exact, start: 1, unit: m, depends: [h], description: Height (state)}
  - {name: v, vr: 2, causality: output, initial: exact, start: 0, unit: m/s, depends: [v], description: Velocity (state)}
  - {name: der(h), vr: 3, causality: local, derivative_of: h, unit: m/s, depends: [v], description: Derivative of h}
  - {name: der(v), vr: 4, causality: local, derivative_of: v, unit: m/s2, depends: [], uses: [g], description: Derivative of v}
  - {name: bounces, vr: 5, causality: output, type: Int32, variability: discrete, depends: [], description: Bounces so far}
  - {name: resting, vr: 6, causality: output, type: Boolean, variability: discrete, depends: [], description: The ball rests on the ground}
  - {name: g, vr: 10, causality: parameter, start: 9.81, unit: m/s2, min: 0, description: Gravity}
  - {name: e, vr: 11, causality: parameter, start: 0.7, unit: "1", min: 0, max: 1, variability: tunable, description: Coefficient of restitution}
  - {name: v_min, vr: 12, causality: parameter, start: 0.1, unit: m/s, min: 0, description: Below this rebound speed the ball rests}
  - {name: kick_at, vr: 13, causality: parameter, start: 2.25, unit: s, description: Time of the kick (time event)}
  - {name: kick, vr: 14, causality: parameter, start: 4, unit: m/s, description: Upward speed added by the kick}
  - {name: kicked, vr: 15, causality: local, type: Boolean, variability: discrete, description: The kick happened}
