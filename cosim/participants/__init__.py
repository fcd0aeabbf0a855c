"""What can take part in a run, each implementing :class:`cosim.master.participant.Participant`.

* :mod:`cosim.participants.fmu`: FMI 2.0 / 3.0 Co-Simulation FMUs through fmpy
  (:mod:`~cosim.participants.fmu_archive`: safe unpacking and model descriptions;
  :mod:`~cosim.participants.fmu_pool`: instances reused across runs of a worker);
* :mod:`cosim.participants.controller`: a Python controller of :mod:`controllers`;
* :mod:`cosim.participants.sources`: time profiles (piecewise linear, step, constant, CSV).
"""
