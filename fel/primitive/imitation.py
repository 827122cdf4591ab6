"""Initializing primitives by imitation (paper Sec. II-B, Eq. 2) and estimating the period by Fourier analysis.

A demonstration is a uniformly sampled joint trajectory ``q_demo`` [rad] covering one or more periods. Its period
is found by Fourier analysis, a truncated Fourier series of that period is fitted to it (filtering noise, and giving
periodic velocities and accelerations analytically), and the weights minimize Eq. 2 on that series::

    E = 1/2 sum_k || tau^2 qdd^k - alpha_z (beta_z (g - q^k) - tau qd^k) - Psi(phi^k) theta ||^2
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fel.primitive.rhythmic import PrimitiveParameters


def estimate_period(q: np.ndarray, dt: float) -> float:
    """Dominant period [s] of a sampled signal (n,) or (n, n_dof) by Fourier analysis.

    The strongest non-zero frequency of the summed power spectrum (mean removed, Hann window), interpolated by a
    quadratic through the log power of the peak and its neighbours, then refined to the period whose 3-harmonic
    Fourier series fits the samples best (within +-10 %).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    n = q.shape[0]
    if n < 8:
        raise ValueError(f"Expected at least 8 samples to estimate a period, got {n}")
    window = np.hanning(n)[:, None]
    spectrum = np.abs(np.fft.rfft((q - q.mean(axis=0)) * window, axis=0)) ** 2
    power = spectrum.sum(axis=1)
    power[0] = 0.0
    k = int(np.argmax(power))
    if k == 0 or not np.isfinite(power[k]) or power[k] <= 0:
        raise ValueError("the demonstration has no oscillation: its spectrum is flat")
    shift = 0.0
    if 1 <= k < len(power) - 1 and min(power[k - 1], power[k + 1]) > 0:
        left, mid, right = np.log(power[k - 1]), np.log(power[k]), np.log(power[k + 1])
        denominator = left - 2.0 * mid + right
        if denominator < 0:
            shift = 0.5 * (left - right) / denominator
    coarse = (n * dt) / (k + shift)
    # Refine: the period whose truncated Fourier series (3 harmonics) leaves the smallest residual.
    t = np.arange(n) * dt
    candidates = coarse * np.linspace(0.9, 1.1, 201)
    for _ in range(3):
        residuals = [_fourier_residual(t, q, period) for period in candidates]
        best = candidates[int(np.argmin(residuals))]
        spacing = candidates[1] - candidates[0]
        candidates = np.linspace(best - spacing, best + spacing, 21)
    return float(best)


def _fourier_residual(t: np.ndarray, q: np.ndarray, period: float) -> float:
    series = fit_fourier(t, q, period, 3)
    return float(np.sum((series.evaluate(t)[0] - q) ** 2))


@dataclass(frozen=True)
class FourierSeries:
    """A periodic signal ``q(t) = c_0 + sum_m a_m cos(m w t) + b_m sin(m w t)``, ``w = 2 pi / period``."""

    period: float  # [s]
    constant: np.ndarray  # (n_dof,)
    cosine: np.ndarray  # (harmonics, n_dof)
    sine: np.ndarray  # (harmonics, n_dof)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, qd, qdd)`` at times ``t`` (n,), each (n, n_dof)."""
        omega = 2.0 * np.pi / self.period
        m = np.arange(1, len(self.cosine) + 1)
        angle = omega * np.outer(np.asarray(t, dtype=float), m)  # (n, H)
        cos, sin = np.cos(angle), np.sin(angle)
        rate = omega * m  # (H,)
        q = self.constant + cos @ self.cosine + sin @ self.sine
        qd = (-sin * rate) @ self.cosine + (cos * rate) @ self.sine
        qdd = (-cos * rate**2) @ self.cosine + (-sin * rate**2) @ self.sine
        return q, qd, qdd


def fit_fourier(t: np.ndarray, q: np.ndarray, period: float, harmonics: int) -> FourierSeries:
    """Least-squares truncated Fourier series of a sampled demonstration ``q`` (n, n_dof) of the given period.

    Works for any span of samples (not only whole periods) and filters noise above ``harmonics`` times the
    fundamental; its analytic derivatives are the demonstration's periodic velocity and acceleration.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    omega = 2.0 * np.pi / period
    angle = omega * np.outer(np.asarray(t, dtype=float), np.arange(1, harmonics + 1))
    design = np.hstack([np.ones((len(t), 1)), np.cos(angle), np.sin(angle)])
    coefficients, *_ = np.linalg.lstsq(design, q, rcond=None)
    return FourierSeries(period=period, constant=coefficients[0], cosine=coefficients[1:harmonics + 1],
                         sine=coefficients[harmonics + 1:])


def imitate(params: PrimitiveParameters, t: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
            g: np.ndarray, ridge: float = 1e-8) -> np.ndarray:
    """Least-squares weights (Eq. 2) for demonstrated ``q, qd, qdd`` (n, n_dof) at times ``t`` (n,) [s].

    Returns:
        theta, (n_dof, n_basis).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float).T).T
    qd = np.atleast_2d(np.asarray(qd, dtype=float).T).T
    qdd = np.atleast_2d(np.asarray(qdd, dtype=float).T).T
    if not (q.shape == qd.shape == qdd.shape) or q.shape[0] != len(t):
        raise ValueError(f"Expected q, qd, qdd of one shape (n, n_dof) with n = len(t) = {len(t)}, got "
                         f"{q.shape}, {qd.shape}, {qdd.shape}")
    tau = params.tau
    target = tau**2 * qdd - params.alpha_z * (params.beta_z * (np.asarray(g) - q) - tau * qd)  # (n, n_dof)
    features = params.basis(params.phase(t))  # (n, n_basis)
    gram = features.T @ features + ridge * np.eye(params.n_basis)
    return np.linalg.solve(gram, features.T @ target).T
