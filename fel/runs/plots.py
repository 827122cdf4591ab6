"""Figures like the paper's: Fig. 3 / 6 (forward trajectory against the system output of a learning joint, before
and after learning) and Fig. 4 (the feedback against time, mean and standard deviation over seeds).

Functions take ``ax=None`` (or axes), draw, and return the figure; they never call ``show()``.
"""

from __future__ import annotations

import warnings

import matplotlib

matplotlib.use("Agg")  # headless: the CLI writes PNG files

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DPI = 120  # [dots per inch] drawn and saved at the same resolution: tight_layout's text layouts are reused by savefig


def plot_forward_trajectories(t_first: np.ndarray, first: list[tuple[np.ndarray, np.ndarray, str]],
                              t_last: np.ndarray, last: list[tuple[np.ndarray, np.ndarray, str]],
                              seed: int, cycles: tuple[int, int]):
    """Fig. 3-style figure, one row per learning joint: (a) first saved cycle, (b) last; forward trajectory solid,
    system output dashed [rad]. ``first``, ``last``: per joint ``(q_d, q, name)``, each (N,). Cycles are numbered from
    0, as in the run table and summary.json."""
    rows = len(first)
    figure, axes = plt.subplots(rows, 2, figsize=(10, 3.6 * rows), sharey="row", squeeze=False, dpi=DPI)
    for row, (joint_first, joint_last) in enumerate(zip(first, last)):
        panels = ((t_first, joint_first, f"(a) initial (cycle {cycles[0]})"),
                  (t_last, joint_last, f"(b) final (cycle {cycles[1]})"))
        for ax, (t, (desired, actual, joint), title) in zip(axes[row], panels):
            desired, actual = _finite(desired), _finite(actual)
            ax.plot(t, desired, "-", color="C0", label=f"forward trajectory $q_{{d}}$ ({joint})")
            ax.plot(t, actual, "--", color="C3", label=f"system output $q$ ({joint})")
            ax.set_xlabel("time [s]")
            ax.set_title(f"{title}: {joint}" if rows > 1 else title)
            ax.grid(alpha=0.3)
        axes[row, 0].set_ylabel("angle [rad]")
        axes[row, 0].legend(loc="best", fontsize=8)
    figure.suptitle(f"seed {seed}")
    figure.tight_layout()
    return figure


def plot_feedback(time: np.ndarray, feedback: np.ndarray, label: str):
    """Fig. 4-style figure: per-cycle mean absolute learning error [N m] against time, mean +- std over seeds.

    ``feedback`` is (S, cycles); NaN (diverged seeds) are left out of the statistics. The band is clipped at zero:
    the feedback is a mean absolute value.
    """
    figure, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=DPI)
    with warnings.catch_warnings():  # cycles after every seed diverged are all NaN: they stay NaN, unplotted
        warnings.simplefilter("ignore", RuntimeWarning)
        mean = np.nanmean(_finite(feedback), axis=0)
        std = np.nanstd(_finite(feedback), axis=0)
    positive = bool((mean > 0).any())  # every seed diverged in its first cycle: nothing to draw on a log scale
    for ax, log_scale in zip(axes, (False, True)):
        ax.plot(time, mean, color="C0", label=f"mean over {feedback.shape[0]} seeds")
        ax.fill_between(time, np.maximum(mean - std, 1e-12 if log_scale else 0.0), mean + std, color="C0",
                        alpha=0.25, label="+- 1 std")
        ax.set_xlabel("time [s]")
        ax.set_ylabel(f"{label} [N m]")
        ax.grid(alpha=0.3, which="both")
        if log_scale and positive:
            ax.set_yscale("log")
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("per-cycle mean of the absolute feedback")
    axes[1].set_title("(log scale)")
    figure.tight_layout()
    return figure


def plot_model_masses(masses: np.ndarray, bodies: list[str]):
    """The model's identified mass of every body [kg] over the cycles (``learning.model``): median over seeds, and the
    range of the seeds. ``masses`` is (S, cycles, n_bodies)."""
    figure, ax = plt.subplots(figsize=(6.5, 3.6), dpi=DPI)
    cycles = np.arange(masses.shape[1])
    with warnings.catch_warnings():  # a diverged seed's cycles are NaN
        warnings.simplefilter("ignore", RuntimeWarning)
        for b, name in enumerate(bodies):
            values = _finite(masses[:, :, b])
            ax.plot(cycles, np.nanmedian(values, axis=0), color=f"C{b % 10}", label=name)
            ax.fill_between(cycles, np.nanmin(values, axis=0), np.nanmax(values, axis=0), color=f"C{b % 10}",
                            alpha=0.2)
    ax.set_xlabel("cycle (the mass after that cycle's update)")
    ax.set_ylabel("identified mass [kg]")
    ax.set_title(f"the model's masses (median and range over {masses.shape[0]} seeds)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    figure.tight_layout()
    return figure


def _finite(values: np.ndarray) -> np.ndarray:
    """``values`` with NaN in place of inf (a diverged seed's numbers are drawn as gaps, never as axis limits)."""
    values = np.asarray(values, dtype=float)
    return np.where(np.isfinite(values), values, np.nan)


def save(figure, path) -> None:
    figure.savefig(path, dpi=DPI)
    plt.close(figure)
