import numpy as np
import pytest

import pinvsc
from pinvsc.sim.results import criterion


# The criteria against closed forms of synthetic error traces (never the library's own quadrature).
NAMES = ("IAE", "ISE", "ITAE", "ITSE")


@pytest.mark.parametrize("c", [2.5, -0.7])
def test_criteria_of_a_constant_error(c):
    """e(t) = c over [0, T]: IAE = |c| T, ISE = c^2 T, ITAE = |c| T^2 / 2, ITSE = c^2 T^2 / 2,
    on an uneven grid (the integrands are at most linear in t: exact for any rule that uses t)."""
    T = 3.0
    t = np.sort(np.concatenate([[0.0, T], np.random.default_rng(1).uniform(0.0, T, 400)]))
    e = np.full_like(t, c)
    want = {"IAE": abs(c) * T, "ISE": c * c * T, "ITAE": abs(c) * T**2 / 2, "ITSE": c * c * T**2 / 2}
    for name in NAMES:
        assert criterion(e, t, name) == pytest.approx(want[name], rel=1e-12), name


def test_criteria_of_a_linear_error():
    """e(t) = -a t over [0, T]: IAE = a T^2/2, ISE = a^2 T^3/3, ITAE = a T^3/3, ITSE = a^2 T^4/4,
    on a fine uneven grid (steps growing from 0 to T)."""
    a, T = 1.5, 2.0
    t = T * np.linspace(0.0, 1.0, 20001) ** 2
    e = -a * t
    want = {"IAE": a * T**2 / 2, "ISE": a * a * T**3 / 3, "ITAE": a * T**3 / 3, "ITSE": a * a * T**4 / 4}
    for name in NAMES:
        assert criterion(e, t, name) == pytest.approx(want[name], rel=1e-7), name


def test_criteria_of_a_sine_error():
    """e(t) = sin 3t over [0, 2] (it changes sign: |e| matters), by the antiderivatives."""
    t = np.linspace(0.0, 2.0, 40001)
    e = np.sin(3 * t)
    r = np.pi / 3  # sin 3t >= 0 on [0, r], <= 0 on [r, 2]

    def F(u):  # antiderivative of t sin 3t
        return -u * np.cos(3 * u) / 3 + np.sin(3 * u) / 9

    def G(u):  # antiderivative of t sin^2 3t
        return u * u / 4 - u * np.sin(6 * u) / 12 - np.cos(6 * u) / 72

    want = {"IAE": (2.0 + 1.0 + np.cos(6.0)) / 3,
            "ISE": 1.0 - np.sin(12.0) / 12.0,
            "ITAE": (F(r) - F(0.0)) - (F(2.0) - F(r)),
            "ITSE": G(2.0) - G(0.0)}
    for name in NAMES:
        assert criterion(e, t, name) == pytest.approx(want[name], rel=1e-6), name


def test_criteria_start_later_and_batch_over_leading_axes():
    """t need not start at 0 (ITAE of 1 over [1, 3] = (9 - 1)/2), and ``(..., T)`` maps to ``(...)``."""
    t = np.linspace(1.0, 3.0, 101)
    c = np.array([[1.0, -2.0, 0.0], [0.5, 3.0, -1.0]])
    e = c[..., None] * np.ones_like(t)
    itae = criterion(e, t, "ITAE")
    assert itae.shape == (2, 3)
    np.testing.assert_allclose(itae, np.abs(c) * 4.0, rtol=1e-12)
    np.testing.assert_allclose(criterion(e, t, "ISE"), c * c * 2.0, rtol=1e-12)


def test_tool_expansion_matches_exact_fk(paper_runs):
    res = paper_runs["sign"]
    exact = res.arm.tool_position(res.traces["q"][0])
    np.testing.assert_allclose(res.tool[0], exact, atol=1e-9)
    ew_exact = np.linalg.norm(res.tool_ref - exact, axis=-1)
    np.testing.assert_allclose(res.ew[0], ew_exact, rtol=1e-5, atol=1e-10)


def test_far_runs_use_exact_fk(arm, ref):
    res = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=0.0, gamma=0.0),
                          settings=arm.sim_settings.replace(horizon=1.0, initial="reference"))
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
