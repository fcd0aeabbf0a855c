"""Paper 1: the road-condition-adaptive longitudinal MPC (``longitudinal_mpc``).

* :mod:`~controllers.longitudinal.vehicle_model`: the point-mass model, its linearisation and ZOH;
* :mod:`~controllers.longitudinal.carima`: the CARIMA model and its prediction matrices;
* :mod:`~controllers.longitudinal.prediction_model`: the vehicle model in CARIMA form per step;
* :mod:`~controllers.longitudinal.cost`: the cost (8) as a QP;
* :mod:`~controllers.longitudinal.constraints`: bounds on u and du;
* :mod:`~controllers.longitudinal.adaptive_weights`: Tables I / II, the road-condition weights;
* :mod:`~controllers.longitudinal.mpc`: the controller.

See docs/longitudinal-mpc.md for the equations as implemented and the paper's errata.
"""
