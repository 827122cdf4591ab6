"""The controller's model of the robot: its URDF loaded into Pinocchio, and what describes its bodies.

- :mod:`fel.model.library`: the robots of ``example-robot-data``, by name;
- :mod:`fel.model.urdf`: the URDF resolved, its text checked, the Pinocchio model built from it;
- :mod:`fel.model.robot`: the Pinocchio model and the rigid-body dynamics the method needs (RNEA, CRBA, ABA, their
  derivatives);
- :mod:`fel.model.inertial`: a body's 10 inertial parameters and their log-Cholesky parametrization.
"""
