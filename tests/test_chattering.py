"""Chattering counted as a control engineer does: swings of the feedback voltage across a band of
+-1 % U_max (a Schmitt trigger), with the hold's ripple beside it; on the SO-101 of examples/arms."""

from pathlib import Path

import numpy as np
import pytest

import pinvsc
from pinvsc.control.sampled_loop import apparent_inertia, derivative_gain_limit
from pinvsc.sim.acceptance import CHATTERING_HZ

SO101 = Path(__file__).resolve().parents[1] / "examples" / "arms" / "so101" / "so101.toml"
# K_sigma per joint for the laws below (a quarter of each sampled loop's bound at gamma = 6 V, lambda = 20):
# fixed here, so that the cases do not move with init's rule
K_SIGMA = [0.000681, 0.000343, 0.000168, 0.000123, 0.000108]


@pytest.fixture(scope="module")
def so101():
    arm, ref, ctl, settings = pinvsc.load_scenario(SO101).build()
    return arm, ref, np.array(K_SIGMA), settings.replace(feedforward="none")


def _hold(arm, ref, ctl, settings, band):
    return pinvsc.simulate(arm, ref, ctl, settings.replace(chattering_band=band), record="metrics").metrics()


def test_a_super_twisting_ripple_of_millivolts_is_not_chattering(so101):
    """The unloaded joints' voltage flips sign around 0 V by tens of mV: every change of sign counts
    ~100/s, the band none; the ripple is reported beside it."""
    arm, ref, k_sigma, settings = so101
    sta = pinvsc.SuperTwisting(lam=60.0, alpha=0.5, beta=5.0, k_sigma=k_sigma, z_max=12.0)
    any_sign, banded = _hold(arm, ref, sta, settings, 0.0), _hold(arm, ref, sta, settings, 0.01)
    assert any_sign["chattering_hold_hz"] > 50  # the hair trigger of every change of sign
    assert banded["chattering_hold_hz"] < CHATTERING_HZ
    assert 0.005 < banded["ripple_hold_v"] < 0.1  # tens of mV rms on a 12 V drive (42 mV here)
    assert banded["ew_end_mm"] < 0.1  # 0.033 mm: the integral term holds the arm


def test_a_bang_bang_limit_cycle_still_is(so101):
    """The sign law with a large gamma swings by volts every sample or two: counted with the band too."""
    arm, ref, k_sigma, settings = so101
    sign = pinvsc.VSC(lam=60.0, gamma=6.0, k_sigma=k_sigma, switch="sign")
    banded = _hold(arm, ref, sign, settings, 0.01)
    assert banded["chattering_hold_hz"] > 100
    assert banded["ripple_hold_v"] > 1.0


def test_the_sampled_loop_bound_in_closed_form():
    """No inductance: u_k = -K_d w_k is stable for K_t K_d T / (R J) < 2, one sample late for < 1."""
    J, R, kt, T = 1e-4, 1.0, 0.1, 1e-3
    assert derivative_gain_limit(J, R, 0.0, kt, 1e-9, T, 0) == pytest.approx(2 * J * R / (kt * T), rel=1e-5)
    assert derivative_gain_limit(J, R, 0.0, kt, 1e-9, T, 1) == pytest.approx(J * R / (kt * T), rel=1e-5)
    slow = derivative_gain_limit(J, R, 5e-3, kt, 1e-9, T, 1)  # an armature lag takes away margin
    assert slow < 0.9 * J * R / (kt * T)


def test_the_bound_is_where_the_loop_starts_to_chatter(so101):
    """The boundary-layer VSC with K_d = 0.4x the bound on every loop holds still; at the bound it
    limit-cycles (the loops couple through M(q): the onset is at 0.5-0.8x here)."""
    arm, ref, _, settings = so101
    D = arm.drive_arrays
    settings = settings.replace(feedforward="model")
    inertia = apparent_inertia(arm, ref.sample(np.zeros(1))["q"][0])
    kd_max = np.array([derivative_gain_limit(J, R, L, kt, ke, settings.sample_period, settings.delay)
                       for J, R, L, kt, ke in zip(inertia, D.resistance, D.inductance, D.torque_constant,
                                                  D.back_emf_constant)])
    gamma, delta, lam = 6.0, 0.05, 20.0

    def vsc(share):  # K_d = K_sigma (gamma / delta + lambda) = share x the bound
        return pinvsc.VSC(lam=lam, gamma=gamma, delta=delta, k_sigma=share * kd_max / (gamma / delta + lam))

    calm, wild = _hold(arm, ref, vsc(0.4), settings, 0.01), _hold(arm, ref, vsc(1.0), settings, 0.01)
    assert calm["chattering_max_hz"] == 0.0 and calm["ew_max_mm"] < 0.05
    assert wild["chattering_hold_hz"] > 100
