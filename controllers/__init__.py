"""Controllers: pure Python (numpy, scipy, osqp), importing neither fmpy nor cosim.

The orchestrator looks controllers up by registered name (:mod:`controllers.registry`) and wraps
each as a participant; see :mod:`controllers.base` for the contract.
"""

from controllers.base import Controller, ParameterError, Signal, make_config
from controllers.registry import create, names, register, spec

__all__ = ["Controller", "ParameterError", "Signal", "make_config", "create", "names", "register", "spec"]
