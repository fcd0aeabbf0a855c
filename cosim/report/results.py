"""Read a run's results back with their types: ``read_results(DIR)`` -> a pandas DataFrame.

``results.csv`` holds numbers and text; ``run.json`` says the FMI type of every column
(``types``), so integers come back exactly (an Int64 or UInt64 keeps all its digits), booleans as
booleans, Binary columns as bytes and String columns as strings (an empty string stays empty);
floats are parsed round-trip exact (the file has ``repr`` precision), so a frame read back equals
the one recorded, bit for bit.
Without a ``run.json`` (a file from elsewhere) pandas' own inference is used. ``results.parquet``
carries its types itself: pandas reads it as it is.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from cosim.master.values import FMI_TYPES


def column_types(folder: Path) -> dict[str, str]:
    """Column -> FMI type, from ``folder/run.json`` (empty when there is none)."""
    meta = folder / "run.json"
    if not meta.is_file():
        return {}
    try:
        return dict(json.loads(meta.read_text()).get("types") or {})
    except (OSError, ValueError):
        return {}


def _convert(values, fmi_type: str):
    kind = FMI_TYPES[fmi_type].kind
    if kind in ("Integer", "Enumeration"):
        exact = [int(v) for v in values]
        return np.array(exact, dtype=FMI_TYPES[fmi_type].numpy)
    if kind in ("Boolean", "Clock"):
        return np.array([str(v).strip().lower() in ("true", "1") for v in values], dtype=bool)
    if kind == "Binary":
        return np.array([bytes.fromhex(str(v)) for v in values], dtype=object)
    return np.array([str(v) for v in values], dtype=object)


def read_results(path: Path | str):
    """The results of a run folder (or of a ``results.csv`` path) with the types of its run.json.

    A folder without results.csv gives its ``results.parquet``, or, after a crash, the Parquet
    parts that reached the disk (``results.parquet.parts/``, read as one table)."""
    import pandas as pd

    path = Path(path)
    if path.is_dir() and path.name.endswith(".parts"):
        return pd.read_parquet(path)
    if path.is_dir() and not (path / "results.csv").exists():
        for candidate in (path / "results.parquet", path / "results.parquet.parts"):
            if candidate.exists():
                return pd.read_parquet(candidate)
    csv = path / "results.csv" if path.is_dir() else path
    if csv.suffix == ".parquet":
        return pd.read_parquet(csv)
    types = column_types(csv.parent)
    text_columns = {c: str for c, t in types.items() if t in FMI_TYPES and FMI_TYPES[t].kind != "Real"}
    frame = pd.read_csv(csv, dtype=text_columns or None, keep_default_na=not text_columns,
                        na_values=[] if text_columns else None, float_precision="round_trip")
    for column, fmi_type in types.items():
        if column in frame.columns and column in text_columns:
            frame[column] = _convert(frame[column].tolist(), fmi_type)
        elif column in frame.columns and frame[column].dtype == object:  # "nan", "inf" read as text
            frame[column] = frame[column].astype(float)
    return frame
