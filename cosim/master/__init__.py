"""The master algorithm and nothing else (libcosim's slave / algorithm / execution split).

* :mod:`cosim.master.time`: time as integer nanosecond ticks;
* :mod:`cosim.master.participant`: the protocol every participant implements, and its call order;
* :mod:`cosim.master.connections`: output -> input links, checked for causality, type, unit;
* :mod:`cosim.master.roles`: the interface a participant must offer to play a part;
* :mod:`cosim.master.algorithm`: fixed-step stepping (decimation, Jacobi / Gauss-Seidel, loops);
* :mod:`cosim.master.execution`: owns time and the step counter, notifies observers.

It imports no reader, no participant implementation, no exporter and no figure.
"""
