# Conformance zoo: FMI 3.0 arrays. Fixed extents (u[3], K[2,3], y[2], bits[2]) and extents given by
# the structural parameter n (w[n], z[n], counts[n]); n may be set in Configuration Mode (max 8).
name: ZooArrays
description: >-
  Conformance zoo: FMI 3.0 arrays with fixed extents (y = K u, K a 2 x 3 matrix) and extents from
  the structural parameter n (z = gain w + index, counts = steps x index) (test FMU, not a plant).
kind: discrete
fmi_versions: [3]
default_experiment: {start_time: 0, stop_time: 1, step_size: 0.1}

variables:
  - {name: n, vr: 1, causality: structuralParameter, type: UInt64, start: 3, max: 8, description: "Extent of w, z and counts"}
  - {name: u, vr: 2, causality: input, type: Float64, dimensions: [3], start: [1, 2, 3], description: Input vector}
  - {name: w, vr: 3, causality: input, type: Float64, dimensions: [n], start: 0, description: Input of extent n}
  - {name: K, vr: 4, causality: parameter, type: Float64, dimensions: [2, 3], start: [1, 0, 0, 0, 1, 1], variability: tunable, description: Gain matrix (row-major)}
  - {name: gain, vr: 5, causality: parameter, type: Float64, start: 2, description: Factor of w in z}
  - {name: y, vr: 10, causality: output, type: Float64, dimensions: [2], depends: [u], uses: [K], description: K u}
  - {name: z, vr: 11, causality: output, type: Float64, dimensions: [n], depends: [w], uses: [gain, n], description: "gain w[i] + i (1-based i)"}
  - {name: counts, vr: 12, causality: output, type: Int32, dimensions: [n], depends: [], uses: [n], description: "steps times i (1-based i)"}
  - {name: bits, vr: 13, causality: output, type: Boolean, dimensions: [2], depends: [], description: "[steps even, steps odd]"}
  - {name: steps, vr: 20, causality: local, type: Int32, variability: discrete, description: Steps taken}
