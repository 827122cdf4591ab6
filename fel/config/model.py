"""The ``learning.model`` section: learning the model's inertial parameters (and, if asked, joint friction) beside the
plan (:mod:`fel.learning.model`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fel.config.reader import Reader


@dataclass(frozen=True)
class ModelLearningConfig:
    """Learning the model's inertial parameters from each cycle's measured motion (:mod:`fel.learning.model`)."""

    learn: bool = False
    bodies: tuple[str, ...] | None = None  # the links whose bodies learn; None: every moving body
    forgetting: float = 0.8  # [1] weight of the data of earlier cycles, per cycle
    prior: float = 0.01  # [1] the pull toward the URDF's parameters, relative to the first cycle's data
    harmonics: int | None = 10  # harmonics of the cycle kept by the data's zero-phase low-pass; None: no filter
    friction: bool = False  # also learn each joint's viscous and Coulomb friction, and compensate them in u_ff
    friction_smoothing: float = 0.01  # [rad/s] the model's Coulomb term: coulomb * tanh(v / friction_smoothing)


WALKER_PRIOR = 1e-6  # a walker's default prior: see parse_model


def parse_model(reader: Reader, raw: Any, walker: bool = False) -> ModelLearningConfig:
    """The validated ``learning.model`` section (``raw`` None: the model does not learn). A walker's defaults differ:
    ``harmonics`` null (its velocities jump at each touchdown) and ``prior`` :data:`WALKER_PRIOR` (at the arms' 0.01
    the hip-only walker's torso, carrying 5 kg more, was learned 2.7 kg too heavy: the prior's weight is relative to
    the mean curvature of the first cycle's data over all the body's coordinates, which the walker's barely moving
    torso spreads over decades; at 1e-6 it is learned to 0.003 kg, tests/test_walker_model_learning.py)."""
    key = "learning.model"
    body = reader.mapping(raw, key, ("learn", "bodies", "forgetting", "prior", "harmonics", "friction",
                                     "friction_smoothing"))
    bodies = body.get("bodies")
    if bodies is not None and (not isinstance(bodies, list) or not bodies
                               or not all(isinstance(b, str) and b.isprintable() and b for b in bodies)):
        raise reader.error(f"{key}.bodies", f"expected a list of link names, got {bodies!r}",
                           "write e.g. 'bodies: [upper_link]', or remove it to learn every moving body")
    forgetting = reader.number(body, "forgetting", key, 0.8, positive=True)
    if forgetting > 1:
        raise reader.error(f"{key}.forgetting", f"{forgetting} is above 1: older cycles would weigh more than new "
                                                "ones", "choose a value in (0, 1] (1: remember every cycle)")
    return ModelLearningConfig(learn=reader.boolean(body, "learn", key, False),
                               bodies=None if bodies is None else tuple(bodies), forgetting=forgetting,
                               prior=reader.number(body, "prior", key, WALKER_PRIOR if walker else 0.01,
                                                   positive=True),
                               harmonics=None if ("harmonics" in body and body["harmonics"] is None)
                               or (walker and "harmonics" not in body)
                               else reader.integer(body, "harmonics", key, 10, minimum=1),
                               friction=reader.boolean(body, "friction", key, False),
                               friction_smoothing=reader.number(body, "friction_smoothing", key, 0.01, positive=True))
