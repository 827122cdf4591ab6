"""Writes configs/rabbit_gait.csv: RABBIT's hand-made leg gait (absolute angles of the left femur and tibia and the
right leg's, half a cycle later), which configs/rabbit.yaml's leg primitives imitate.

One leg over a walk cycle of T = 1 s (stance in the first half, swing in the second), w = 2 pi / T, s = sin(w t):

    femur(t) = -a cos(w t) + c sin(2 w t)
    tibia(t) = femur(t) + k s^2 ((1 - s) / 2)^3 + b ((1 + cos(w (t - T / 2))) / 2)^8

``a = 0.2`` rad: the stance femur goes from -a (ahead) to +a, a step of about 2 (0.8 m) sin(a) = 0.32 m in 0.5 s
(0.64 m/s); ``c = 0.07`` rad: both femurs still move at the switch (the stance leg forward, the landing leg back),
so the landing foot comes down at 0.28 m/s (a transversal touchdown, where the paper's straight-legged sinusoid
grazes); ``k = 0.8`` rad: the knee bends in swing (0.8 rad at mid-swing) and hardly in stance; ``b = 0.01`` rad: the
stance knee bends a little at the end of its stance, so that the straight landing leg reaches the ground 2.9 ms before
the gait clock's switch (inside the last control step of the step at 200 Hz, with 2.1 ms to spare on the early side
and 2.9 ms on the late side). The swing foot clears the ground by at least 6.6 mm between 0.02 s after lift-off and
0.03 s before touchdown (the height of the legs' closed form, sum of l cos(angle)). Usage: ``PYTHONPATH=. python
benchmarks/rabbit_gait.py [OUT.csv]``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

A, C, K, B, PERIOD, RATE, PERIODS = 0.2, 0.07, 0.8, 0.01, 1.0, 200, 4


def leg(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(femur, tibia) absolute angles [rad] of one leg at times t [s] (stance on [0, T/2) of each cycle)."""
    w = 2 * np.pi / PERIOD
    s = np.sin(w * t)
    femur = -A * np.cos(w * t) + C * np.sin(2 * w * t)
    knee = K * s**2 * ((1 - s) / 2) ** 3 + B * ((1 + np.cos(w * (t - PERIOD / 2))) / 2) ** 8
    return femur, femur + knee


def main(out: Path) -> None:
    t = np.arange(PERIODS * PERIOD * RATE) / RATE
    columns = leg(t) + leg(t + PERIOD / 2)
    rows = ["t,left_femur,left_tibia,right_femur,right_tibia"]
    rows += [",".join(f"{x:.12f}" for x in (ti, *(c[i] for c in columns))) for i, ti in enumerate(t)]
    out.write_text("\n".join(rows) + "\n")


if __name__ == "__main__":
    default = Path(__file__).resolve().parents[1] / "configs" / "rabbit_gait.csv"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
