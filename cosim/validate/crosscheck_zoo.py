"""The conformance zoo (``fmus/zoo``) laid out as an FMI Cross-Check tree, with fmpy as the oracle.

``python -m cosim.validate.crosscheck_zoo DIR`` (or :func:`write_zoo_tree`) writes, for every zoo
FMU and each interface it has, ``DIR/fmus/<FMI version>/<cs|me>/<platform>/cosim-zoo/<version>/
<Model>/`` with the FMU, ``_ref.opt`` (the FMU's DefaultExperiment), ``_in.csv`` for FMUs with
inputs (a step at a repeated time stamp for numbers and booleans; String and Binary inputs keep
their start values; array inputs are held at their start values) and ``_ref.csv``: the result of
``fmpy.simulate_fmu`` on the same experiment and inputs. ``cosim crosscheck DIR`` then checks cosim
against fmpy by the Cross-Check's rules.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import sys
from pathlib import Path

import numpy as np

TOOL = "cosim-zoo"


def _cases(stem: str, md) -> list[tuple[str, str, str]]:
    """(FMI version, cs|me, fmpy fmi_type) of one zoo FMU."""
    if "-fmi1-" in stem:
        kind = stem.rsplit("-", 1)[1]
        return [("1.0", kind, "CoSimulation" if kind == "cs" else "ModelExchange")]
    version = "3.0" if stem.endswith("-fmi3") else "2.0"
    return [(version, kind, fmi_type) for kind, fmi_type, present in (
        ("cs", "CoSimulation", md.coSimulation is not None), ("me", "ModelExchange", md.modelExchange is not None))
        if present]


def _input_table(md, stop: float):
    """(structured array for fmpy, DataFrame for _in.csv) of the FMU's inputs."""
    import pandas as pd

    from cosim.participants.fmu_variables import element_names

    inputs = [v for v in md.modelVariables if v.causality == "input"]
    if not inputs:
        return None, None
    times = [0.0, stop / 2, stop / 2, stop]
    table = {"time": times}
    fields = [("time", np.float64)]
    for v in inputs:
        kind = v.type
        if kind in ("String", "Binary"):
            continue
        if getattr(v, "shape", None):  # an array: held at its start values (fmpy takes no array input)
            starts = [float(x) for x in str(v.start).split()] if v.start is not None else [0.0]
            elements = element_names(v.name, tuple(v.shape))
            for i, element in enumerate(elements):
                table[element] = [starts[i] if len(starts) == len(elements) else starts[0]] * len(times)
            continue
        start = v.start
        if kind in ("Real", "Float64", "Float32"):
            low = float(start or 0.0)
            values = [low, low + 1.0, low - 2.0, low - 1.0]
            dtype = np.float64
        elif kind == "Boolean":
            first = str(start).lower() in ("true", "1")
            values = [first, first, not first, not first]
            dtype = np.bool_
        else:
            from cosim.master.values import FMI_TYPES, fmi_type_name

            first = int(start or 0)
            high = FMI_TYPES[fmi_type_name(kind, int(md.fmiVersion[0]))].high
            if kind == "Enumeration":
                other = 2 if first != 2 else 3  # an item of the zoo's enumeration (Off, Slow, Fast)
            else:
                other = first + 1 if high is None or first < min(high, 2**63 - 1) else first - 1
            values = [first, first, other, other]
            dtype = np.uint64 if kind == "UInt64" else np.int64
        table[v.name] = values
        fields.append((v.name, dtype))
    signal = np.array(list(zip(*[table[name] for name, _ in fields])), dtype=fields) if len(fields) > 1 else None
    return signal, pd.DataFrame(table)


def _flatten(result) -> dict[str, np.ndarray]:
    """fmpy's result as columns, arrays as one column per element (``y[1]``, ``A[1,2]``)."""
    columns = {}
    for name in result.dtype.names:
        data = result[name]
        if data.ndim == 1:
            columns[name] = data
            continue
        shape = data.shape[1:]
        for index in np.ndindex(*shape):
            columns[f"{name}[{','.join(str(i + 1) for i in index)}]"] = data[(slice(None), *index)]
    # the Cross-Check's CSV files are numeric: booleans as 0 and 1
    return {k: v.astype(np.int64) if v.dtype == np.bool_ else v for k, v in columns.items()}


def write_zoo_tree(root: Path | str, fmus: dict[str, Path] | None = None) -> list[Path]:
    """Write the tree (module docstring); returns the case folders."""
    import fmpy
    import pandas as pd
    from fmpy import read_model_description, simulate_fmu

    from cosim import __version__
    from cosim.fmubuild import build_all

    if fmus is None:
        fmus = {r.path.stem: r.path for r in build_all() if r.group == "zoo"}
    root = Path(root)
    folders = []
    for stem, path in sorted(fmus.items()):
        md = read_model_description(str(path))
        model = md.modelName
        e = md.defaultExperiment
        start, stop = float(e.startTime or 0), float(e.stopTime)
        step = float(e.stepSize) if getattr(e, "stepSize", None) else (stop - start) / 100  # FMI 1.0 has none
        tolerance = float(e.tolerance) if e.tolerance else None
        for version, kind, fmi_type in _cases(stem, md):
            platform = fmpy.platform if version != "3.0" else fmpy.platform_tuple
            folder = root / "fmus" / version / kind / platform / TOOL / __version__ / model
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(path, folder / f"{model}.fmu")
            signal, table = _input_table(md, stop)
            if table is not None:
                table.replace({True: 1, False: 0}).to_csv(folder / f"{model}_in.csv", index=False)
            with contextlib.redirect_stdout(io.StringIO()):  # fmpy prints "missing input" for String inputs
                result = simulate_fmu(str(path), fmi_type=fmi_type, start_time=start, stop_time=stop,
                                      output_interval=step, input=signal, relative_tolerance=tolerance)
            if fmi_type == "ModelExchange":  # fmpy also records at events: keep the communication points
                grid = start + step * np.arange(round((stop - start) / step) + 1)
                keep = [int(np.flatnonzero(np.isclose(result["time"], t, rtol=0, atol=1e-9))[-1])
                        for t in grid if np.isclose(result["time"], t, rtol=0, atol=1e-9).any()]
                result = result[keep]
            pd.DataFrame(_flatten(result)).to_csv(folder / f"{model}_ref.csv", index=False)
            (folder / f"{model}_ref.opt").write_text(
                f"StepSize,{step!r}\nStartTime,{start!r}\nStopTime,{stop!r}\nRelTol,{tolerance or 0.0!r}\n")
            folders.append(folder)
    return folders


if __name__ == "__main__":  # pragma: no cover - python -m cosim.validate.crosscheck_zoo DIR
    for f in write_zoo_tree(sys.argv[1] if len(sys.argv) > 1 else "zoo-crosscheck"):
        print(f)
