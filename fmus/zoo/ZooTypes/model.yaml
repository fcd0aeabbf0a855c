# Conformance zoo: every FMI variable type as an input echoed to an output of the same type, and
# discrete counters that exercise the ends of the integer ranges (an Int64 counter that passes 2^53,
# a UInt64 counter that wraps past 2^64 - 1), a String label, a Boolean, an Enumeration and a Binary
# value with a NUL byte. FMI 2.0 has the FMI 2.0 types only (fmi_versions: [3] marks the others).
name: ZooTypes
description: >-
  Conformance zoo: one input of every FMI type echoed to an output of the same type, and counters
  at the ends of the integer ranges (Int64 past 2^53, UInt64 wrapping at 2^64), a String label, a
  toggling Boolean, a cycling Enumeration and a Binary value (test FMU, not a plant).
kind: discrete
fmi_versions: [1, 2, 3]
default_experiment: {start_time: 0, stop_time: 1, step_size: 0.1}
enumerations:
  Mode: {Off: 1, Slow: 2, Fast: 3}

variables:
  # ---- inputs (FMI 2.0 and 3.0)
  - {name: real_in, vr: 1, causality: input, type: Float64, start: 0.5, description: Float64 input}
  - {name: int_in, vr: 2, causality: input, type: Int32, start: -7, description: Int32 input}
  - {name: bool_in, vr: 3, causality: input, type: Boolean, start: false, description: Boolean input}
  - {name: string_in, vr: 4, causality: input, type: String, start: "", max_size: 64, description: String input}
  - {name: enum_in, vr: 5, causality: input, type: Enumeration, declared_type: Mode, start: Off, description: Enumeration input}
  # ---- inputs (FMI 3.0 only)
  - {name: f32_in, vr: 6, causality: input, type: Float32, start: 0.25, fmi_versions: [3], description: Float32 input}
  - {name: i8_in, vr: 7, causality: input, type: Int8, start: -128, fmi_versions: [3], description: Int8 input}
  - {name: u8_in, vr: 8, causality: input, type: UInt8, start: 255, fmi_versions: [3], description: UInt8 input}
  - {name: i16_in, vr: 9, causality: input, type: Int16, start: -32768, fmi_versions: [3], description: Int16 input}
  - {name: u16_in, vr: 10, causality: input, type: UInt16, start: 65535, fmi_versions: [3], description: UInt16 input}
  - {name: u32_in, vr: 11, causality: input, type: UInt32, start: 4294967295, fmi_versions: [3], description: UInt32 input}
  - {name: i64_in, vr: 12, causality: input, type: Int64, start: -9223372036854775808, fmi_versions: [3], description: Int64 input}
  - {name: u64_in, vr: 13, causality: input, type: UInt64, start: 18446744073709551615, fmi_versions: [3], description: UInt64 input}
  - {name: binary_in, vr: 14, causality: input, type: Binary, start: "00ff", max_size: 32, fmi_versions: [3], description: Binary input}

  # ---- echoes (direct feedthrough)
  - {name: real_out, vr: 21, causality: output, type: Float64, depends: [real_in], description: real_in}
  - {name: int_out, vr: 22, causality: output, type: Int32, depends: [int_in], description: int_in}
  - {name: bool_out, vr: 23, causality: output, type: Boolean, depends: [bool_in], description: bool_in}
  - {name: string_out, vr: 24, causality: output, type: String, max_size: 64, depends: [string_in], description: string_in}
  - {name: enum_out, vr: 25, causality: output, type: Enumeration, declared_type: Mode, depends: [enum_in], description: enum_in}
  - {name: f32_out, vr: 26, causality: output, type: Float32, depends: [f32_in], fmi_versions: [3], description: f32_in}
  - {name: i8_out, vr: 27, causality: output, type: Int8, depends: [i8_in], fmi_versions: [3], description: i8_in}
  - {name: u8_out, vr: 28, causality: output, type: UInt8, depends: [u8_in], fmi_versions: [3], description: u8_in}
  - {name: i16_out, vr: 29, causality: output, type: Int16, depends: [i16_in], fmi_versions: [3], description: i16_in}
  - {name: u16_out, vr: 30, causality: output, type: UInt16, depends: [u16_in], fmi_versions: [3], description: u16_in}
  - {name: u32_out, vr: 31, causality: output, type: UInt32, depends: [u32_in], fmi_versions: [3], description: u32_in}
  - {name: i64_out, vr: 32, causality: output, type: Int64, depends: [i64_in], fmi_versions: [3], description: i64_in}
  - {name: u64_out, vr: 33, causality: output, type: UInt64, depends: [u64_in], fmi_versions: [3], description: u64_in}
  - {name: binary_out, vr: 34, causality: output, type: Binary, max_size: 32, depends: [binary_in], fmi_versions: [3], description: binary_in}

  # ---- counters (discrete states, no feedthrough)
  - {name: steps, vr: 40, causality: output, type: Int32, depends: [], uses: [steps0], description: Steps taken plus steps0}
  - {name: flag, vr: 41, causality: output, type: Boolean, depends: [], uses: [flag0], description: Toggles every step}
  - {name: mode, vr: 42, causality: output, type: Enumeration, declared_type: Mode, depends: [], uses: [mode0], description: Cycles Off Slow Fast}
  - {name: label, vr: 43, causality: output, type: String, max_size: 64, depends: [], uses: [prefix, steps0], description: prefix followed by steps}
  - {name: count, vr: 44, causality: output, type: Int64, depends: [], uses: [count0], fmi_versions: [3], description: count0 plus the steps taken (passes 2^53)}
  - {name: ucount, vr: 45, causality: output, type: UInt64, depends: [], uses: [ucount0], fmi_versions: [3], description: ucount0 plus the steps taken modulo 2^64}
  - {name: blob, vr: 46, causality: output, type: Binary, max_size: 8, depends: [], uses: [steps0], fmi_versions: [3], description: "Three bytes: steps mod 256, 0, 255"}

  # ---- parameters
  - {name: steps0, vr: 50, causality: parameter, type: Int32, start: 0, description: Initial value of steps}
  - {name: flag0, vr: 51, causality: parameter, type: Boolean, start: true, description: Initial value of flag}
  - {name: mode0, vr: 52, causality: parameter, type: Enumeration, declared_type: Mode, start: Slow, description: Initial value of mode}
  - {name: prefix, vr: 53, causality: parameter, type: String, start: "step ", max_size: 32, description: Text before the step count in label}
  - {name: scale, vr: 54, causality: parameter, type: Float64, start: 1.0, variability: tunable, description: Factor of real_out}
  - {name: count0, vr: 55, causality: parameter, type: Int64, start: 9007199254740990, fmi_versions: [3], description: Initial value of count (2^53 - 2)}
  - {name: ucount0, vr: 56, causality: parameter, type: UInt64, start: 18446744073709551613, fmi_versions: [3], description: Initial value of ucount (2^64 - 3)}
