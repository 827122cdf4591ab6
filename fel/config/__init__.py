"""The configuration: a YAML experiment read into strict, frozen dataclasses, one module per section.

- :mod:`fel.config.reader`: typed values out of a YAML mapping, with the key path in every error;
- :mod:`fel.config.core`: the experiment (``robot``, ``joints``, ``control``, ``learning``, ``run``) and
  :func:`~fel.config.core.load_config`;
- :mod:`fel.config.joints`: the ``joints:`` section (roles, gains, targets, the primitives' initialization);
- :mod:`fel.config.walker`: the ``walker:`` section (a legged robot on the ground);
- :mod:`fel.config.plant`: the ``plant:`` section (the world, when it is not the model);
- :mod:`fel.config.model`: ``learning.model`` (learning the model's inertial parameters);
- :mod:`fel.config.ilc`: ``learning.ilc`` (the ILC baseline).
"""
