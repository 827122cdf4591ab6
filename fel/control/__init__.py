"""The control law ``u = u_ff + u_fb`` (paper Sec. II-C, II-D) and what it costs.

- :mod:`fel.control.feedback`: the PD feedback ``u_fb``, tracking or stabilizing per joint;
- :mod:`fel.control.feedforward`: the feedforward ``u_ff = f(q_d, qd_d, qdd_d)`` (Eq. 7) and ``df/dtheta`` (Eq. 10);
- :mod:`fel.control.seed_models`: the controller's model, one per seed (when the model is learned);
- :mod:`fel.control.memory`: the memory a run will take, estimated before anything is allocated.
"""
