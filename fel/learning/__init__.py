"""What learns: the primitives' weights by feedback error learning, and the baselines beside them.

- :mod:`fel.learning.learner`: the learner interface and Eq. 10 (per cycle or online);
- :mod:`fel.learning.gauss_newton`: the second-order rule (Levenberg-Marquardt on the closed-loop model);
- :mod:`fel.learning.closed_loop`: the lifted closed-loop sensitivity ``G = de/dtheta`` of a cycle;
- :mod:`fel.learning.ilc`: the ILC baseline (a learned feedforward torque);
- :mod:`fel.learning.registry`: which learner a config's ``learning`` section asks for.
"""
