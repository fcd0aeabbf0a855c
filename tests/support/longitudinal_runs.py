"""The run file of a longitudinal controller on a flat road with a step of the reference speed."""

from __future__ import annotations

import textwrap


def step_road_text(fmu, mpc_parameters: str, v0: float, step_at: float, v_from: float, v_to: float,
                   stop: float, record: str) -> str:
    """``mpc`` (longitudinal_mpc with ``mpc_parameters``, a YAML flow mapping) drives the plant FMU
    from ``v0``; the reference steps from ``v_from`` to ``v_to`` [m/s] at ``step_at`` [s]; the road
    is flat (theta = 0, s = 0.1); ``record`` lists the recorded signals."""
    return textwrap.dedent(f"""\
        time: {{stop: {stop}, step: 0.1}}
        participants:
          plant: {{fmu: "{fmu}", role: longitudinal_plant, parameters: {{v0: {v0}}}}}
          mpc: {{controller: longitudinal_mpc, parameters: {mpc_parameters}}}
          road:
            source:
              v_ref: {{profile: step, times: [0, {step_at:g}], values: [{v_from:g}, {v_to:g}], unit: m/s}}
              theta: {{profile: constant, value: 0.0, unit: rad}}
              s: {{profile: constant, value: 0.1, unit: "1"}}
        connections:
          - {{from: plant.v, to: mpc.v}}
          - {{from: road.v_ref, to: mpc.v_ref}}
          - {{from: road.theta, to: mpc.theta}}
          - {{from: road.s, to: mpc.s}}
          - {{from: mpc.u, to: plant.u}}
          - {{from: road.theta, to: plant.theta}}
          - {{from: road.s, to: plant.s}}
        record: [{record}]
        """)
