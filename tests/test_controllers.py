"""Controllers as plug-ins: the laws, their interface, super-twisting, and a
controller defined here, outside pinvsc, simulated and optimised unchanged."""

from dataclasses import dataclass, replace
from typing import ClassVar

from pathlib import Path

import numpy as np
import pytest
from numba import njit

import pinvsc
from kernel_steps import control_kernel
from pinvsc.sim import kernels as kern
from pinvsc.control import Controller
from pinvsc.errors import ChoiceError, ParameterError


def test_paper_gains():
    c = pinvsc.paper_vsc("sign")
    assert (float(c.lam), float(c.gamma), float(c.k_sigma), float(c.delta)) == (13.74, 3.837, 0.01, 0.05)
    assert c.switch == "sign"


@pytest.mark.parametrize("name", ["lam", "gamma", "k_sigma"])
def test_negative_gain_rejected(name):
    with pytest.raises(ParameterError, match=name):
        pinvsc.VSC(**{name: -1.0})


@pytest.mark.parametrize("delta", [0.0, -0.05, np.nan])
def test_delta_must_be_positive(delta):
    with pytest.raises(ParameterError, match="delta"):
        pinvsc.VSC(delta=delta)


def test_unknown_switch_lists_choices():
    with pytest.raises(ChoiceError) as info:
        pinvsc.VSC(switch="tanh")
    assert "'sign'" in str(info.value) and "'sat'" in str(info.value)


def test_gain_shapes():
    n = 3
    assert pinvsc.VSC().gains(n).shape == (len(pinvsc.VSC.params), 1, 3)
    assert pinvsc.VSC(lam=[1, 2, 3]).gains(n)[0].tolist() == [[1, 2, 3]]
    g = pinvsc.VSC(lam=np.arange(1, 5)[:, None]).gains(n)
    assert g.shape == (len(pinvsc.VSC.params), 4, 3)
    with pytest.raises(ParameterError, match="joints"):
        pinvsc.VSC(lam=[1, 2]).gains(n)
    with pytest.raises(ParameterError, match="batch"):
        pinvsc.VSC(lam=np.ones((4, 1)), gamma=np.ones((3, 1))).gains(n)
    with pytest.raises(ParameterError, match="no field"):
        pinvsc.VSC().replace(kappa=1.0)


def _one_step(controller, e, ed, umax=24.0, ff=0.0, band=0.0, C=None, A=None, S=None):
    """One control step of the composed kernel for one loop, measured (e, ed) given; ``ff`` the
    feedforward [V], ``band`` the chattering band (share of U_max); C, A, S carried from a previous step."""
    n, K = 1, 1
    P = np.zeros((13, n))
    P[kern.P_UMAX] = umax
    G = controller.gains(n)
    S = controller.initial_law_state(np.zeros((K, n)), G) if S is None else S
    O = np.zeros((len(controller.traces), K, n))
    Mt = np.array([-e, -ed], dtype=float).reshape(2, 1, 1)  # theta_r = 0: e = -theta
    C = np.zeros((kern.N_SIGNAL_ROWS, K, n)) if C is None else C
    A = np.zeros((kern.N_ACCUMULATORS, K, n)) if A is None else A
    control = control_kernel(controller.law)
    ffs = np.full(1, float(ff))
    control(np.zeros(1), np.zeros(1), Mt, P, G, S, O, np.ones(1, bool), C, A, 1e-4, np.zeros((0, K, n)), 0,
            ffs, ffs, band)
    return C, A, {nm: O[i, 0, 0] for i, nm in enumerate(controller.traces)}, S


def test_vsc_law_matches_equations():
    """One control evaluation against eqs. (3), (5), (6), with clipping."""
    e, ed = 0.3, 0.7
    lam, gamma, ks, delta = 13.74, 3.837, 0.01, 0.05
    sigma = ks * (lam * e + ed)
    for switch, u1 in (("sign", gamma * np.sign(sigma)), ("sat", gamma * np.clip(sigma / delta, -1, 1))):
        C, A, tr, _ = _one_step(pinvsc.VSC(lam, gamma, ks, delta, switch), e, ed)
        assert tr["sigma"] == pytest.approx(sigma)
        assert tr["u1"] == pytest.approx(u1)
        assert C[kern.C_U, 0, 0] == pytest.approx(u1 + ks * lam * ed)
    C, A, _, _ = _one_step(pinvsc.VSC(lam, gamma, ks, delta, "sign"), e, ed, umax=0.5)
    assert C[kern.C_U, 0, 0] == pytest.approx(0.5)
    assert A[kern.A_SATTIME, 0, 0] == pytest.approx(1e-4)


def test_pd_law():
    C, _, tr, _ = _one_step(pinvsc.PD(kp=12.0, kd=0.8), 0.05, -0.2)
    assert tr["u1"] == pytest.approx(12.0 * 0.05) and tr["u2"] == pytest.approx(0.8 * -0.2)
    assert C[kern.C_U, 0, 0] == pytest.approx(12.0 * 0.05 - 0.8 * 0.2)


def test_pd_rejects_negative():
    with pytest.raises(ParameterError, match="kp"):
        pinvsc.PD(kp=-1)


def test_kernel_friction_equals_friction_torque(arm, rng):
    """The compiled friction of the plant kernels is pinvsc.model.drives.friction_torque."""
    from pinvsc.sim.state import plant_parameters as _plant_parameters

    P = _plant_parameters(arm, 1e-4)
    v = rng.uniform(-0.5, 0.5, (40, arm.nv))
    v[0], v[1], v[2] = 0.0, 1e-4, -3e-3  # at rest, inside the regularisation, on the Stribeck curve
    ours = np.array([[kern._friction(vk[j], P, j) for j in range(arm.nv)] for vk in v])
    np.testing.assert_allclose(ours, arm.friction(v), rtol=1e-12, atol=1e-15)


# Numbers of the implementation before the controllers became plug-ins (commit
# abfdd5d, paper arm, horizon 1 s, arm's own digital controller): the move of
# the laws into their classes must not change them beyond round-off. The
# reference method (dynamics_every=1) is the method of that time. The arm is the
# paper arm of that time (its second calibration, examples/paper_variants/paper_arm_cal2.urdf).
CAL2 = Path(__file__).resolve().parents[1] / "examples" / "paper_variants" / "paper_arm_cal2.urdf"
BEFORE = {
    ("sat", 0): (0.00010757936863424735, 4.665497911638407),
    ("sat", 1): (0.00017587664346975856, 9.85587926885089),
    ("sign", 0): (8.736645180655497e-05, 11.900030755636138),
    ("sign", 1): (0.00024159623723964002, 21.42447586706733),
    ("pd", 0): (0.00010803444676117424, 4.665488140590675),
    ("pd", 1): (0.000244405885614785, 292.59704551701293),
}


@pytest.mark.parametrize("name, delay", list(BEFORE))
def test_results_unchanged_by_the_plugin_move(name, delay):
    arm = pinvsc.Robot.from_urdf(CAL2, tool_frame="tool")
    ref = pinvsc.paper_reference(arm)
    ctl = pinvsc.PD(kp=10.5, kd=0.9) if name == "pd" else pinvsc.paper_vsc(name)
    m = pinvsc.simulate(arm, ref, ctl, record="metrics",
                        settings=arm.sim_settings.replace(horizon=1.0, delay=delay, dynamics_every=1)).metrics()
    itae, energy = BEFORE[(name, delay)]
    assert m["ITAE"] == pytest.approx(itae, rel=1e-12)
    assert m["energy_J"] == pytest.approx(energy, rel=1e-12)


# ------------------------------------------------------------ super-twisting
def test_super_twisting_sliding_variable_converges_on_a_step(arm, ref):
    """A step load: the arm starts with zero current (gravity unbalanced); sigma converges."""
    ctl = pinvsc.SuperTwisting(lam=40.0, alpha=2.0, beta=20.0)
    res = pinvsc.simulate(arm, ref, ctl, settings=arm.sim_settings.replace(initial="reference", horizon=2.5))
    t = res.t
    sigma = np.abs(res.traces["sigma"][0, :, :2])  # the loops that carry gravity
    early = sigma[t < 0.1].max()
    late = sigma[t > 1.5].max()
    assert early > 0 and late < early / 20, (early, late)
    # the integral term has taken over the holding voltage
    z_hold = arm.drive_arrays.resistance[:2] * res.final_state["current"][0, :2]
    assert np.all(np.sign(res.traces["u1"][0, -1, :2]) == np.sign(z_hold))


def test_super_twisting_tracks_the_paper_line_continuously(arm, ref, paper_runs):
    """Continuous control, no boundary layer: no chattering, and the integral term removes
    the holding error that the first-order laws keep (sat: 0.32 mm at the paper's gains)."""
    res = pinvsc.simulate(arm, ref, pinvsc.SuperTwisting(lam=40.0, alpha=2.0, beta=20.0))
    m = res.metrics()
    assert not m["diverged"] and m["ew_max_mm"] < 0.1 * paper_runs["sat"].metrics()["ew_max_mm"]
    assert m["chattering_max_hz"] < 5
    s = res.traces["sigma"][0]
    assert np.abs(s[len(s) // 10:]).max() < 0.01


# ------------------------------------------- a controller pinvsc does not know
@njit
def _law_filtered_pd(e, ed, G, S, O, k, j, dt):
    """PD with its rate through a first-order filter of time constant tau."""
    a = dt / (G[2, k, j] + dt)
    S[0, k, j] += a * (ed - S[0, k, j])
    O[0, k, j] = S[0, k, j]
    return G[0, k, j] * e + G[1, k, j] * S[0, k, j]


@dataclass(frozen=True)
class FilteredPD(Controller):
    kp: object = 10.0
    kd: object = 0.8
    tau: object = 2e-3

    params: ClassVar[tuple] = ("kp", "kd", "tau")
    positive: ClassVar[tuple] = ("tau",)
    n_states: ClassVar[int] = 1
    traces: ClassVar[tuple] = ("ed_filtered",)
    bounds: ClassVar[dict] = {"kp": (1.0, 100.0), "kd": (0.05, 5.0)}

    @property
    def law(self):
        return _law_filtered_pd


def test_a_new_controller_simulates_and_optimises_unchanged(arm, ref):
    ctl = FilteredPD()
    # its start-up transient asks joint2 for more than its 25 N m rating: said, not hidden
    with pytest.warns(pinvsc.errors.LimitWarning, match="joint 'joint2': peak torque"):
        res = pinvsc.simulate(arm, ref, ctl, settings=arm.sim_settings.replace(horizon=0.5))
    assert "ed_filtered" in res.traces and not res.diverged[0]
    # the default equilibrium start found the holding error numerically (Newton on the law)
    e0 = res.traces["e"][0, 0]
    u_hold = arm.drive_arrays.resistance * res.initial_state["current"][0]
    np.testing.assert_allclose(10.0 * e0, u_hold, rtol=1e-6, atol=1e-9)
    opt = pinvsc.optimize(arm, ref, controller=ctl, tune=("kp", "kd"), settings=replace(arm.sim_settings, horizon=0.3),
                          options={"maxiter": 6, "basin_check": 4, "progress": False})
    assert opt.x_names == ["kp", "kd"] and isinstance(opt.controller, FilteredPD)
    assert opt.fun <= opt.history[0][1] * (1 + 1e-12)
    assert opt.to_json()["controller"]["type"] == "FilteredPD"
    with pytest.raises(pinvsc.errors.OptimizationError, match="tau"):
        pinvsc.optimize(arm, ref, controller=ctl, tune=("kp", "tau"), options={"maxiter": 2})


def test_super_twisting_chatters_less_than_saturation_at_no_worse_tracking(arm, ref):
    """Saturation reaches a few hundredths of a mm only with gains at the chattering onset of the
    sampled loops (the tool-space optimum); super-twisting tracks better with no chattering."""
    sat = pinvsc.simulate(arm, ref, pinvsc.VSC(lam=90.0, gamma=3.8, switch="sat"), record="metrics").metrics()
    sta = pinvsc.simulate(arm, ref, pinvsc.SuperTwisting(lam=40.0, alpha=2.0, beta=20.0), record="metrics").metrics()
    assert sta["ew_max_mm"] <= sat["ew_max_mm"]
    assert sat["chattering_max_hz"] > 50 and sta["chattering_max_hz"] < 5


def test_vsc_without_its_switching_term_warns():
    """gamma = 0 leaves U = K_sigma lambda ed, which does not pull the error back (121 mm on the
    paper's line): valid, but warned (docs/simulation.md)."""
    import warnings

    from pinvsc.errors import ParameterWarning

    with pytest.warns(ParameterWarning, match="gamma = 0 switches the sliding term off"):
        pinvsc.VSC(gamma=[3.8, 0.0, 3.8])
    with warnings.catch_warnings():
        warnings.simplefilter("error", ParameterWarning)
        pinvsc.VSC(gamma=1e-3)


# ------------------------------------------------------------ feedforward and the chattering count
def test_feedforward_is_added_before_the_clip():
    """U = law + U_ff, then clipped to +-U_max."""
    law = pinvsc.PD(kp=12.0, kd=0.0)
    C, _, _, _ = _one_step(law, 0.05, 0.0, ff=2.5)
    assert C[kern.C_U, 0, 0] == pytest.approx(12.0 * 0.05 + 2.5)
    C, _, _, _ = _one_step(law, 0.05, 0.0, umax=3.0, ff=2.5)
    assert C[kern.C_U, 0, 0] == pytest.approx(3.0)  # 3.1 V asked, 3 V allowed


def _reversals(signal, band, umax=10.0, ff=0.0):
    """Reversals the kernel counts for a feedback voltage sequence (a PD with kp = 1 on e = signal)."""
    C = A = None
    for v in signal:
        C, A, _, _ = _one_step(pinvsc.PD(kp=1.0, kd=0.0), float(v), 0.0, umax=umax, ff=ff, band=band, C=C, A=A)
    return int(A[kern.A_REV, 0, 0])


def test_schmitt_trigger_counts_swings_across_the_band_only():
    """A ripple inside +-1 % U_max is no reversal; a swing across the band is; band 0 counts every sign."""
    t = np.arange(400) * 1e-3
    ripple = 0.05 * np.sin(2 * np.pi * 50 * t)  # 50 mV at 50 Hz on a 10 V drive: 0.5 % of U_max
    assert _reversals(ripple, band=0.01) == 0
    assert _reversals(ripple, band=0.0) == 39  # every zero crossing: 2 per period over 20 periods, less the first
    bang = 2.0 * np.sign(np.sin(2 * np.pi * 25 * t))  # a bang-bang limit cycle at +-2 V, 25 Hz
    assert _reversals(bang, band=0.01) == 19
    # a swing from above to inside the band and back counts nothing; across to the other side counts once
    assert _reversals([0.5, 0.05, 0.5, 0.05, -0.5], band=0.01) == 1


def test_the_count_is_of_the_feedback_voltage():
    """A steady feedforward does not hide (or make) reversals: the law's swing across the band counts."""
    t = np.arange(200) * 1e-3
    swing = 0.5 * np.sign(np.sin(2 * np.pi * 25 * t))  # +-0.5 V around a 5 V holding voltage
    assert _reversals(swing, band=0.01, ff=5.0) == _reversals(swing, band=0.01) == 9


# ------------------------------------------------------------------------ integral action
def test_vsc_integral_action_is_the_paper_law_at_zero():
    """lam_i = 0 gives eq. (3) to the last bit; lam_i > 0 adds lam_i z to sigma."""
    e, ed = 0.3, 0.7
    base = _one_step(pinvsc.VSC(switch="sat"), e, ed)
    zero = _one_step(pinvsc.VSC(switch="sat", lam_i=0.0), e, ed)
    assert base[2]["sigma"] == zero[2]["sigma"] and base[0][kern.C_U, 0, 0] == zero[0][kern.C_U, 0, 0]
    S = np.full((1, 1, 1), 0.2)  # z = 0.2 rad s
    _, _, tr, S = _one_step(pinvsc.VSC(switch="sat", lam_i=5.0), 0.01, 0.0, S=S)
    assert tr["sigma"] == pytest.approx(0.01 * (13.74 * 0.01 + 5.0 * 0.2))


def test_vsc_integral_is_conditional_and_clamped():
    """z integrates e only inside the boundary layer, and never beyond |K_sigma lam_i z| = delta."""
    ctl = pinvsc.VSC(switch="sat", lam_i=50.0, k_sigma=0.01, delta=0.05)
    S = np.zeros((1, 1, 1))
    _one_step(ctl, 10.0, 0.0, S=S)  # sigma = 1.37 > delta: saturated, no integration
    assert S[0, 0, 0] == 0.0
    for _ in range(20000):
        _one_step(ctl, 0.1, 0.0, S=S)  # sigma = 0.01374 + 0.5 z: integrates while it is below delta
    assert S[0, 0, 0] == pytest.approx((0.05 - 0.01374) / 0.5, abs=2e-5)  # stops at the layer's edge
    S[:] = 0.0
    for _ in range(20000):
        _one_step(ctl, 0.1, -2.0, S=S)  # sigma = -0.00626 + 0.5 z stays inside: z runs into its clamp
    assert S[0, 0, 0] == pytest.approx(0.05 / (0.01 * 50.0))
