"""cosim: co-simulation of vehicle plant FMUs with model-predictive controllers."""

__version__ = "0.2.0"
