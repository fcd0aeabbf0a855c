"""Studies over several runs that are not verdicts: comparison files (:mod:`cosim.studies.compare`,
``cosim compare``: run each variant, tabulate the metrics, draw one figure)."""
