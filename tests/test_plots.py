"""The run folder's figures (fel/runs/plots.py) keep every
label inside the figure and clear of the other axes with their
fixed margins (no ``tight_layout``), for one to four rows of Fig. 3 and long feedback labels; Fig. 4's band is never
below zero on the linear axis."""

from __future__ import annotations

import numpy as np
import pytest

from fel.runs import plots


def _texts_inside(figure) -> list[str]:
    """What is drawn outside the figure: each axes' tight box (the tick labels drawn, axis labels, title, legend) and
    the figure's own texts (the suptitle) [descriptions]."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    box = figure.bbox
    boxes = [(f"axes {i}", ax.get_tightbbox(renderer)) for i, ax in enumerate(figure.axes)]
    boxes += [(t.get_text(), t.get_window_extent(renderer)) for t in figure.texts if t.get_text()]
    return [name for name, extent in boxes if extent.x0 < box.x0 - 0.5 or extent.y0 < box.y0 - 0.5
            or extent.x1 > box.x1 + 0.5 or extent.y1 > box.y1 + 0.5]


def _tick_labels_clear_of_other_axes(figure) -> list[str]:
    """Axes whose drawn axis decorations (tick labels, axis label) or title run into another axes' frame."""
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    clashes = []
    for i, ax in enumerate(figure.axes):
        parts = [ax.xaxis.get_tightbbox(renderer), ax.yaxis.get_tightbbox(renderer),
                 ax.title.get_window_extent(renderer)]
        for j, other in enumerate(figure.axes):
            frame = other.get_window_extent(renderer)
            if j != i and any(part is not None and part.overlaps(frame) for part in parts):
                clashes.append(f"axes {i} into axes {j}")
    return clashes


@pytest.mark.parametrize("rows", [1, 2, 4])
def test_forward_trajectory_figure_keeps_its_labels_inside(rows):
    t = np.linspace(0.0, 1.0, 100)
    joints = [(1e3 * np.sin(t), -1e3 * np.cos(t), f"panda_joint{i}") for i in range(rows)]  # wide tick labels
    figure = plots.plot_forward_trajectories(t, joints, t + 499.0, joints, 12, (0, 499))
    assert _texts_inside(figure) == [] and _tick_labels_clear_of_other_axes(figure) == []
    plots.plt.close(figure)


def test_feedback_figure_keeps_its_labels_inside_and_its_band_above_zero():
    feedback = np.abs(np.random.default_rng(0).normal(1.0, 2.0, size=(20, 500)))  # std above the mean
    figure = plots.plot_feedback(np.arange(500) + 1.0, feedback, "summed feedback")
    assert _texts_inside(figure) == [] and _tick_labels_clear_of_other_axes(figure) == []
    band = figure.axes[0].collections[0].get_paths()[0].vertices
    assert band[:, 1].min() >= 0.0
    plots.plt.close(figure)


def test_model_mass_figure_keeps_its_labels_inside():
    masses = 1.0 + 0.01 * np.random.default_rng(1).normal(size=(4, 30, 3))
    figure = plots.plot_model_masses(masses, ["lower_link", "upper_link", "payload_body"])
    assert _texts_inside(figure) == []
    plots.plt.close(figure)
