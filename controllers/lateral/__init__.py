"""Paper 2: the lateral lane-change / obstacle-avoidance MPC (``lateral_mpc``).

* :mod:`~controllers.lateral.bicycle_model`: the corrected bicycle model, ZOH, speed scheduling;
* :mod:`~controllers.lateral.qp`: the condensed QP in absolute steering angles;
* :mod:`~controllers.lateral.estimator`: the offset-free augmented model and Kalman gain;
* :mod:`~controllers.lateral.reference`: lane-change and obstacle references and constraints;
* :mod:`~controllers.lateral.mpc`: the controller.

See docs/lateral-mpc.md for the equations as implemented and the paper's errata.
"""
