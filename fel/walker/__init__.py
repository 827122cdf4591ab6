"""Walkers: legged robots on the ground (the paper's planar biped, Sec. III-B, Figs. 4b and 6).

Modules, bottom up: :mod:`~fel.walker.contact` (point-foot contact dynamics), :mod:`~fel.walker.pinned` (the pinned
stance in absolute angles: the feedforward and its Jacobian), :mod:`~fel.walker.plant` (integration and impacts),
:mod:`~fel.walker.feedback` (the stabilizer interface and the PD), :mod:`~fel.walker.orbit` (the hip-only walker's
zero-dynamics orbit), :mod:`~fel.walker.lqr` (the periodic LQR about it), :mod:`~fel.walker.stats` and
:mod:`~fel.walker.summary` (what a run records), :mod:`~fel.walker.rollout` (a batch's state and logs),
:mod:`~fel.walker.actuation` (the actuators and the LQR stabilizer, built), :mod:`~fel.walker.motion` (the plant's
step, falls and contact failures), :mod:`~fel.walker.experiment` (the cycle, on the shared core of
:mod:`fel.experiment`).
"""
