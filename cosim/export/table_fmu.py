"""Signal sources as FMUs: a cosim ``source:`` participant packaged as an FMI 2.0 CS FMU.

Other tools cannot run cosim's source participants, so ``cosim export-ssp`` packages each as a
small table FMU (pythonfmu; slave module :mod:`cosim.export.pythonfmu_slaves.table_slave`). The
breakpoints of every signal (CSV columns included: they are read with cosim's CSV reader) go to
``resources/table.json`` as exact doubles; the FMU reproduces the source participant's outputs bit
for bit (see the slave's docstring for the time rounding). It needs a Python in the importer
(pythonfmu), but not cosim.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

from cosim.documents import scratch
from cosim.export.controller_fmu import ControllerFMUError, _pythonfmu_build, finish_pythonfmu
from cosim.participants.sources import SourceParticipant

SLAVE_MODULE = "cosim_table_{name}"  # one module name per source (see cosim.export.controller_fmu)


def model_name_of(participant: str) -> str:
    """``road`` -> ``RoadTable``."""
    return "".join(part.capitalize() for part in participant.split("_") if part) + "Table"


def build_table_fmu(source: SourceParticipant, out: Path | str, hold: float | None = None) -> Path:
    """Write ``source`` (its profiles, units, descriptions) as an FMU to ``out``.

    ``hold`` [s]: the source is decimated (``step:`` in the run file); the FMU holds its values
    on the grid ``start + k hold`` whatever step it is given, as cosim publishes them."""
    try:
        from pythonfmu import FmuBuilder
    except ImportError as exc:
        raise ControllerFMUError(f"packaging a source needs pythonfmu (pip install pythonfmu): {exc}") from None
    from cosim import __version__

    model = model_name_of(source.name)
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", model):
        raise ControllerFMUError(f"cannot make an FMU model identifier from source name '{source.name}'")
    signals = []
    for name, profile in source.profiles.items():
        variable = source.outputs[name]
        signals.append({"name": name, "unit": variable.unit, "description": variable.description,
                        "interpolation": profile.interpolation,
                        "times": profile.times.tolist(), "values": profile.values.tolist()})
    config = {"model_name": model, "cosim_version": __version__, "signals": signals, "hold": hold,
              "description": f"cosim source '{source.name}' as a table FMU ({len(signals)} signals: "
                             f"{', '.join(s['name'] for s in signals)}). Needs a Python in the importer "
                             f"(pythonfmu), not cosim."}
    out = Path(out)
    template = Path(__file__).with_name("pythonfmu_slaves") / "table_slave.py"
    with scratch.temporary("cosim-table-fmu-") as tmp:
        tmp_dir = Path(tmp)
        script = tmp_dir / f"{SLAVE_MODULE.format(name=source.name)}.py"
        script.write_text(template.read_text(encoding="utf-8")
                          + f"\n\nclass {model}(CosimTableSlave):\n"
                            f"    \"\"\"cosim source '{source.name}' (see the module docstring).\"\"\"\n",
                          encoding="utf-8")
        table = tmp_dir / "table.json"
        table.write_text(json.dumps(config), encoding="utf-8")
        out.parent.mkdir(parents=True, exist_ok=True)
        _pythonfmu_build(FmuBuilder, script, out, [table])
    finish_pythonfmu(out)
    return out
