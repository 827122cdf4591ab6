"""The ``learning.ilc`` section: the ILC baseline, a learned feedforward torque per phase sample
(``learning.method: ilc``, :mod:`fel.learning.ilc`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from fel.config.reader import Reader

ILC_MODELS = ("lifted", "identity")


@dataclass(frozen=True)
class IlcConfig:
    """Iterative learning control of a feedforward torque per phase sample (``learning.method: ilc``, see
    :mod:`fel.learning.ilc`): ``w_{j+1} = Q[w_j + gain * L e_j]``."""

    model: str = "lifted"  # L: "lifted" (Tikhonov-regularized inverse of the linearized cycle) or "identity"
    gain: float = 1.0  # [1] the fraction of the model's correction applied per cycle
    regularization: float = 0.1  # [1] Tikhonov weight (lifted; the lifted map is torque to torque)
    lead: int = 1  # [control steps] the phase lead of e (identity)
    cutoff_hz: float | None = 20.0  # [Hz] Q: harmonics of the cycle above this are removed; None: no filter


def parse_ilc(reader: Reader, raw: Any) -> IlcConfig:
    """The validated ``learning.ilc`` section (``raw`` None: the defaults)."""
    key = "learning.ilc"
    ilc_raw = reader.mapping(raw, key, ("model", "gain", "regularization", "lead", "cutoff_hz"))
    return IlcConfig(model=reader.choice(ilc_raw, "model", key, ILC_MODELS, "lifted"),
                     gain=reader.number(ilc_raw, "gain", key, 1.0, positive=True),
                     regularization=reader.number(ilc_raw, "regularization", key, 0.1, nonnegative=True),
                     lead=reader.integer(ilc_raw, "lead", key, 1, minimum=0),
                     cutoff_hz=reader.number(ilc_raw, "cutoff_hz", key, 20.0, positive=True, allow_none=True))
