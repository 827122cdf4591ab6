"""The world the controller acts on: engines that integrate a robot, apart from the controller's model of it.

The controller (primitive, feedforward, feedback, learner) knows the *model* (``robot:``) and sees nothing of the world
but measured ``q, v``; it sends a torque ``tau`` to hold for one control period. The world is built from the
``plant:`` section (:mod:`fel.config.plant`):

- :mod:`fel.plant.engine`: the engine interface (S copies of a robot, each advanced under a held torque);
- :mod:`fel.plant.pinocchio_plant`: fel's own batched RK4/ABA engine;
- :mod:`fel.plant.mujoco_plant`: MuJoCo as an independent engine (optional extra ``mujoco``);
- :mod:`fel.plant.description`: the plant's URDF with its perturbations (mass scalings, payload);
- :mod:`fel.plant.world`: the world a batch of seeds acts on (latency, measurement noise, changes during a run).
"""
