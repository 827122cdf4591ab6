"""Writes configs/rabbit_gait.csv: RABBIT's hand-made leg gait (absolute angles of the left femur and tibia and the
right leg's, half a cycle later), which configs/rabbit.yaml's leg primitives imitate.

One leg over a walk cycle of T = 1 s (stance in the first half, swing in the second), w = 2 pi / T, s = sin(w t):

    femur(t) = -a cos(w t) + c sin(2 w t),     tibia(t) = femur(t) + k s^2 (1 - s) / 2

``a = 0.2`` rad: the stance femur goes from -a (ahead) to +a, the legs straight and mirrored at each switch, a step of
2 (0.8 m) sin(a) = 0.318 m in 0.5 s (0.64 m/s); ``c = 0.05`` rad: both femurs still move at the switch (the stance
leg forward, the landing leg back), so the landing foot comes down at 0.2 m/s and the lifting foot goes up at 0.2
m/s (a transversal touchdown and lift-off, where the paper's straight-legged sinusoid grazes); ``k = 0.8`` rad: the
knee bends in swing (0.8 rad at mid-swing, the foot 0.128 m above the ground at most) and by at most 0.06 rad in
stance, straight at the switches. Usage: ``PYTHONPATH=. python benchmarks/rabbit_gait.py [OUT.csv]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

A, C, K, PERIOD, RATE, PERIODS = 0.2, 0.05, 0.8, 1.0, 200, 4


def leg(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(femur, tibia) absolute angles [rad] of one leg at times t [s] (stance on [0, T/2) of each cycle)."""
    w = 2 * np.pi / PERIOD
    s = np.sin(w * t)
    femur = -A * np.cos(w * t) + C * np.sin(2 * w * t)
    return femur, femur + K * s**2 * (1 - s) / 2


def main(out: Path) -> None:
    t = np.arange(PERIODS * PERIOD * RATE) / RATE
    columns = leg(t) + leg(t + PERIOD / 2)
    rows = ["t,left_femur,left_tibia,right_femur,right_tibia"]
    rows += [",".join(f"{x:.12f}" for x in (ti, *(c[i] for c in columns))) for i, ti in enumerate(t)]
    out.write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    default = Path(__file__).resolve().parents[1] / "configs" / "rabbit_gait.csv"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
