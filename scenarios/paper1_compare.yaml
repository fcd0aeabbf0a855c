# Paper 1: the adaptive-weight MPC against named fixed-weight baselines over the same 100 s road.
#   cosim compare scenarios/paper1_compare.yaml --out out/paper1
# writes out/paper1/comparison.png (the six panels of the paper's Fig 2), metrics.md / .csv and
# one results folder per run. Eq 13 (DJ) is reported for the adaptive run against each baseline;
# its value depends mostly on the baseline (docs/longitudinal-mpc.md), hence several of them.
kind: comparison
name: paper1
description: Road-condition-adaptive vs fixed-weight longitudinal MPC (paper 1, Fig 2 and eq 13)
figure: longitudinal
reference: adaptive
runs:
  adaptive: {run: paper1_adaptive.yaml, label: adaptive}
  adaptive_preview:
    run: paper1_adaptive.yaml
    label: "adaptive, reference preview"
    # the road profile's v_ref over the horizon instead of the current v_ref held constant
    set: {mpc.reference_preview: true}
  fixed_equal:
    run: paper1_fixed.yaml
    label: "fixed: equal W = 1/4"
  fixed_equal_preview:
    run: paper1_fixed.yaml
    label: "fixed: equal W = 1/4, reference preview"
    set: {mpc.reference_preview: true}
  fixed_nominal:
    run: paper1_fixed.yaml
    label: "fixed: nominal road"
    # the adaptive weights on the first road condition (flat, s = 0.1), then never adapted
    set: {mpc.W: [0.298611, 0.229167, 0.118056, 0.354166]}
  fixed_dry:
    run: paper1_fixed.yaml
    label: "fixed: dry asphalt"
    # the adaptive weights on a flat dry road (s = 0.3)
    set: {mpc.W: [0.270833, 0.145833, 0.145833, 0.437501]}
  fixed_tracking:
    run: paper1_fixed.yaml
    label: "fixed: tracking"
    set: {mpc.W: [0.7, 0.1, 0.1, 0.1]}
  fixed_comfort:
    run: paper1_fixed.yaml
    label: "fixed: comfort"
    set: {mpc.W: [0.1, 0.4, 0.1, 0.4]}
  fixed_economy:
    run: paper1_fixed.yaml
    label: "fixed: economy"
    set: {mpc.W: [0.1, 0.1, 0.7, 0.1]}
