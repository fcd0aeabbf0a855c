"""A small validation suite on the PI speed loop (VehicleLongitudinal FMU + pi_speed), for the
suite and baseline tests: the base run file, a suite file writer, a 2 x 2 matrix and criteria."""

import textwrap


def base_run(tmp_path, fmu, stop=20.0, step=0.1, step_at=2.0, name="base"):
    """The PI loop's run file ``tmp_path/NAME.yaml``: the reference steps from 15 to 20 m/s at
    ``step_at`` [s]; the controller samples at the communication step ``step`` [s]."""
    path = tmp_path / f"{name}.yaml"
    path.write_text(textwrap.dedent(f"""\
        time: {{stop: {stop}, step: {step}}}
        participants:
          plant: {{fmu: "{fmu}", role: longitudinal_plant, parameters: {{v0: 15.0}}}}
          ctrl: {{controller: pi_speed, parameters: {{sample_period: {step}}}}}
          road:
            source:
              v_ref: {{profile: step, times: [0, {step_at}], values: [15, 20], unit: m/s}}
              theta: {{profile: constant, value: 0.0, unit: rad}}
              s: {{profile: constant, value: 0.1, unit: "1"}}
        connections:
          - {{from: plant.v, to: ctrl.v}}
          - {{from: road.v_ref, to: ctrl.v_ref}}
          - {{from: road.theta, to: ctrl.theta}}
          - {{from: ctrl.u, to: plant.u}}
          - {{from: road.theta, to: plant.theta}}
          - {{from: road.s, to: plant.s}}
        record: [plant.v, road.v_ref, ctrl.u]
        """))
    return path


def suite_file(tmp_path, matrix, criteria):
    path = tmp_path / "suite.yaml"
    path.write_text(f"name: t\nbase: base.yaml\nmatrix:\n{textwrap.indent(textwrap.dedent(matrix), '  ')}"
                    f"criteria:\n{textwrap.indent(textwrap.dedent(criteria), '  ')}")
    return path


MATRIX = """\
gain:
  - {label: soft, set: {ctrl.kp: 0.6}}
  - {label: firm, set: {ctrl.kp: 1.2}}
mass: {parameter: plant.m, values: [1200, 1800]}
"""
CRITERIA = """\
- {name: settles, expr: "settling_time(plant.v, target=20, band=0.5) < 12", after: 2.0}
- {name: bounded, expr: "max(abs(ctrl.u)) <= 3.0"}
"""
