import numpy as np
import pytest

import pinvsc
from pinvsc.results import criterion


def test_criteria_formulas():
    t = np.linspace(0, 2, 20001)
    e = np.sin(3 * t)
    assert criterion(e, t, "IAE") == pytest.approx(np.trapezoid(np.abs(e), t))
    # ISE of sin(3t) over [0, 2]: t/2 - sin(6 t)/12 at t = 2
    assert criterion(e, t, "ISE") == pytest.approx(1.0 - np.sin(12.0) / 12.0, rel=1e-6)
    assert criterion(np.ones_like(t), t, "ITAE") == pytest.approx(2.0)
    assert criterion(2 * np.ones_like(t), t, "ITSE") == pytest.approx(8.0)


def test_tool_expansion_matches_exact_fk(paper_runs):
    res = paper_runs["sign"]
    exact = res.arm.tool_position(res.traces["q"][0])
    np.testing.assert_allclose(res.tool[0], exact, atol=1e-9)
    ew_exact = np.linalg.norm(res.tool_ref - exact, axis=-1)
    np.testing.assert_allclose(res.ew[0], ew_exact, rtol=1e-5, atol=1e-10)


def test_far_runs_use_exact_fk(arm, ref):
    res = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=0.0, gamma=0.0), horizon=1.0, initial="reference")
    dq = np.abs(res.traces["q"][0] - res.ref["q"]).max()
    assert dq > 0.01
    np.testing.assert_allclose(res.tool[0], arm.tool_position(res.traces["q"][0]), atol=1e-12)


def test_metrics_keys_and_units(paper_runs):
    m = paper_runs["sat"].metrics()
    for key in ("IAE", "ISE", "ITAE", "ITSE", "IAE_joint", "ITSE_joint", "ew_max_mm", "energy_J",
                "peak_voltage_V", "voltage_saturation_s", "chattering_hz", "diverged"):
        assert key in m
    assert len(m["IAE_joint"]) == 3
    res = paper_runs["sat"]
    assert m["ew_max_mm"] == pytest.approx(res.ew[0].max() * 1e3)
    assert m["energy_J"] == pytest.approx(res.energy_per_motor.sum())
    assert m["peak_voltage_V"] <= res.arm.drive_arrays.voltage_limit.max()


def test_plot_has_the_papers_panels(paper_runs):
    fig = paper_runs["sat"].plot()
    titles = [ax.get_title() for ax in fig.axes]
    assert any("Fig. 3" in t for t in titles) and any("Fig. 5" in t for t in titles)
    import matplotlib.pyplot as plt

    plt.close(fig)
