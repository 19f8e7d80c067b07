import numpy as np
import pytest

import pinvsc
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
    assert pinvsc.VSC().kernel_gains(n)[0].shape == (1, 3)
    assert pinvsc.VSC(lam=[1, 2, 3]).kernel_gains(n)[0].tolist() == [[1, 2, 3]]
    g = pinvsc.VSC(lam=np.arange(1, 5)[:, None]).kernel_gains(n)
    assert g[0].shape == (4, 3) and g[1].shape == (4, 3)
    with pytest.raises(ParameterError, match="joints"):
        pinvsc.VSC(lam=[1, 2]).kernel_gains(n)
    with pytest.raises(ParameterError, match="batch"):
        pinvsc.VSC(lam=np.ones((4, 1)), gamma=np.ones((3, 1))).kernel_gains(n)


def test_control_law_matches_equations():
    """One control evaluation against eqs. (3), (5), (6), with clipping."""
    from pinvsc import _kernels as kern

    n, K = 1, 1
    P = np.zeros((12, n))
    P[kern.P_N] = 2.0
    P[kern.P_UMAX] = 24.0
    X = np.zeros((3, K, n))
    X[kern.X_Q] = 0.1
    X[kern.X_V] = -0.2
    theta_r, theta_rd = np.array([0.5]), np.array([0.3])
    e, ed = 0.5 - 2 * 0.1, 0.3 - 2 * (-0.2)
    lam, gamma, ks, delta = 13.74, 3.837, 0.01, 0.05
    G = np.array([lam, gamma, ks, delta], dtype=float).reshape(4, 1, 1)
    sigma = ks * (lam * e + ed)
    for mode, u1 in ((kern.MODE_SIGN, gamma * np.sign(sigma)),
                     (kern.MODE_SAT, gamma * np.clip(sigma / delta, -1, 1))):
        C = np.zeros((6, K, n))
        A = np.zeros((7, K, n))
        kern.control(theta_r, theta_rd, X, P, mode, G, np.ones(1, bool), C, A, 1e-4, np.zeros((0, K, n)), 0)
        assert C[kern.C_SIGMA, 0, 0] == pytest.approx(sigma)
        assert C[kern.C_U1, 0, 0] == pytest.approx(u1)
        assert C[kern.C_U, 0, 0] == pytest.approx(u1 + ks * lam * ed)
    P[kern.P_UMAX] = 0.5
    kern.control(theta_r, theta_rd, X, P, kern.MODE_SIGN, G, np.ones(1, bool), C, A, 1e-4, np.zeros((0, K, n)), 0)
    assert C[kern.C_U, 0, 0] == pytest.approx(0.5)
    assert A[kern.A_SATTIME, 0, 0] == pytest.approx(1e-4)


def test_pd_rejects_negative():
    with pytest.raises(ParameterError, match="kp"):
        pinvsc.PD(kp=-1)
