"""What a run's figure shows: the paper's labels only on the paper arm, any arm's path in its own
plane, and the hold past the reference's end shaded in every time plot."""

from __future__ import annotations

import numpy as np
import pytest

import pinvsc
from pinvsc.viz.plotting import hold_span, is_paper_arm, path_plane, plot_comparison, plot_result

PAPER_MARKS = ("Fig. 3", "Fig. 4", "Fig. 5", "paper y", "eq. 11")


def _texts(fig) -> str:
    """Every text of a figure: titles, axis labels, legend entries, the suptitle."""
    out = [t.get_text() for t in fig.findobj(lambda a: hasattr(a, "get_text"))]
    for ax in fig.axes:
        out += [ax.get_title(), ax.get_xlabel(), ax.get_ylabel()]
    return "\n".join(out)


@pytest.fixture(scope="module")
def panda_line(panda):
    """The Panda on a short +y line (2 cm in 0.3 s), run 0.5 s past its end (a hold at B)."""
    arm, _, ctl = panda
    q0 = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.8])
    start = arm.tool_position(q0)
    ref = pinvsc.line_reference(arm, start, start + [0.0, 0.02, 0.0], duration=0.3, q0=q0)
    return pinvsc.simulate(arm, ref, ctl, check_limits=False, settings=arm.sim_settings.replace(horizon=ref.duration + 0.5))


def test_the_papers_labels_only_on_the_paper_arm(paper_runs, panda_line):
    import matplotlib.pyplot as plt

    assert is_paper_arm(paper_runs["sat"].arm) and not is_paper_arm(panda_line.arm)
    fig = paper_runs["sat"].plot()
    text = _texts(fig)
    assert all(mark in text for mark in PAPER_MARKS), text
    other = plot_result(panda_line)
    text = _texts(other)
    assert not any(mark in text for mark in PAPER_MARKS), text
    assert "along the path, +y [mm]" in text
    # explicit either way
    assert "Fig. 3" not in _texts(plot_result(paper_runs["sat"], paper=False))
    plt.close("all")


def test_the_path_panel_of_a_y_line_spans_the_line(panda_line):
    import matplotlib.pyplot as plt

    fig = plot_result(panda_line)
    ax = fig.axes[0]
    ref_line = ax.get_lines()[0]
    xs, ys = ref_line.get_xdata(), ref_line.get_ydata()
    assert np.ptp(xs) == pytest.approx(20.0, rel=1e-3)  # the 2 cm line, along the axis [mm]
    assert np.ptp(ys) < 1e-6  # the reference is straight: nothing across
    actual = ax.get_lines()[1]
    assert np.ptp(actual.get_xdata()) > 10.0 and np.ptp(actual.get_ydata()) > 0
    plt.close(fig)


def test_path_plane_axes():
    line = np.outer(np.linspace(0, 1, 11), [0.0, 0.1, 0.0]) + [0.3, 0.0, 0.5]
    _, along, across = path_plane(line)
    np.testing.assert_allclose(along, [0, 1, 0], atol=1e-12)
    assert abs(across @ along) < 1e-12 and np.linalg.norm(across) == pytest.approx(1.0)
    bent = line + np.outer(np.sin(np.linspace(0, np.pi, 11)), [0.0, 0.0, 0.01])
    _, _, across = path_plane(bent)
    np.testing.assert_allclose(np.abs(across), [0, 0, 1], atol=1e-9)
    # a straight line, the actual path off it along x: the plane holds that deviation
    _, _, across = path_plane(line, line + np.outer(np.sin(np.linspace(0, np.pi, 11)), [1e-4, 0, 0]))
    np.testing.assert_allclose(np.abs(across), [1, 0, 0], atol=1e-9)


def _hold_patches(ax):
    return [p for p in ax.patches if p.get_label() == "hold"]


def test_the_hold_is_shaded_in_every_time_plot(panda_line, paper_runs):
    import matplotlib.pyplot as plt

    span = hold_span(panda_line)
    assert span == pytest.approx((0.3, panda_line.t[-1])) and panda_line.t[-1] > 0.79
    fig = plot_result(panda_line)
    for ax in fig.axes[1:4]:  # the three time plots (an e_r twin axis, when there is one, comes after)
        (patch,) = _hold_patches(ax)
        x0, x1 = patch.get_x(), patch.get_x() + patch.get_width()
        assert (x0, x1) == pytest.approx(span)
        assert [t.get_text() for t in ax.get_legend().get_texts()].count("hold") == 1
    assert not _hold_patches(fig.axes[0])  # the path panel has no time axis
    both = plot_comparison({"a": panda_line, "b": panda_line})
    assert all(len(_hold_patches(ax)) == 1 for ax in both.axes)
    # a run that ends with its reference: no hold drawn
    assert hold_span(paper_runs["sat"]) is None
    assert not any(_hold_patches(ax) for ax in paper_runs["sat"].plot().axes)
    plt.close("all")


def test_a_reference_hold_attribute_is_shaded():
    """The reference's coming ``hold`` [s] (read with getattr, so absent today) marks the interval too."""
    import types

    ref = types.SimpleNamespace(duration=0.3, hold=0.5)
    res = types.SimpleNamespace(reference=ref, t=np.linspace(0.0, 0.8, 9))
    assert hold_span(res) == pytest.approx((0.3, 0.8))
    res.reference = types.SimpleNamespace(duration=0.8)
    assert hold_span(res) is None
