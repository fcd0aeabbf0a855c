"""Reading results: metrics, step-response figures, figures and ``cosim plot``.

* :mod:`cosim.report.metrics`: ``metrics.json`` of a run (longitudinal, lateral);
* :mod:`cosim.report.signals`: settling time, overshoot, time above a bound;
* :mod:`cosim.report.figures`: the study figures (paper 1's Fig 2, the lateral figure);
* :mod:`cosim.report.plot`: one panel per unit, or the study figure of a run.

Nothing here runs a simulation.
"""
