"""An independent engine: MuJoCo's mass matrix and bias forces of the paper arm
(built from the URDF's numbers as MJCF, rotor inertia as joint armature) equal
Pinocchio's, so the dynamics do not rest on one library alone.

And a closed-loop check: a whole run of the paper arm under the paper's VSC,
written here around ``mujoco.mj_step`` (RK4) from the paper's equations (digital
controller, DC drives, friction, eq. 12 energy), gives the same e_w,max and E
as :func:`pinvsc.simulate` within 2 %, for sat and sign; and the same loop
with K_t 5 % off does not, so the check can fail."""

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import pinvsc

pytestmark = pytest.mark.slow  # the module's runs take seconds each: `pytest -m "not slow"` skips them

mujoco = pytest.importorskip("mujoco")

TINY_MASS, TINY_INERTIA = 1e-9, 1e-12  # MuJoCo needs mass on a moving body


def _paper_mjcf(arm) -> str:
    root = ET.parse(pinvsc.paper_arm_urdf()).getroot()

    def link(name):
        inertial = root.find(f"link[@name='{name}']/inertial")
        return float(inertial.find("mass").get("value")), float(inertial.find("inertia").get("iyy"))

    def offset(joint):
        return float(root.find(f"joint[@name='{joint}']/origin").get("xyz").split()[0])

    (m1, i1), (m2, i2), (m3, _) = link("link1"), link("link2"), link("wrist_mass")
    a1, a2 = offset("joint2"), offset("joint3")
    arm_j = [d.armature for d in arm.drives]
    t = TINY_INERTIA
    return f"""
<mujoco>
  <option gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="link1">
      <joint name="joint1" type="hinge" axis="0 -1 0" armature="{arm_j[0]!r}"/>
      <inertial pos="{a1 / 2!r} 0 0" mass="{m1!r}" diaginertia="{t} {i1!r} {i1!r}"/>
      <body name="link2" pos="{a1!r} 0 0">
        <joint name="joint2" type="hinge" axis="0 -1 0" armature="{arm_j[1]!r}"/>
        <inertial pos="{a2 / 2!r} 0 0" mass="{m2!r}" diaginertia="{t} {i2!r} {i2!r}"/>
        <body name="wrist" pos="{a2!r} 0 0">
          <inertial pos="0 0 0" mass="{m3!r}" diaginertia="{t} {t} {t}"/>
        </body>
        <body name="link3" pos="{a2!r} 0 0">
          <joint name="joint3" type="hinge" axis="0 -1 0" armature="{arm_j[2]!r}"/>
          <inertial pos="0 0 0" mass="{TINY_MASS}" diaginertia="{t} {t} {t}"/>
          <site name="tool" pos="0 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>"""


@pytest.fixture(scope="module")
def engines():
    arm = pinvsc.load_paper_arm()
    model = mujoco.MjModel.from_xml_string(_paper_mjcf(arm))
    return arm, model, mujoco.MjData(model)


vec = arrays(np.float64, 3, elements=st.floats(-3.0, 3.0))


@settings(max_examples=60, deadline=None)
@given(q=vec, v=vec)
def test_mass_matrix_and_bias_match_mujoco(engines, q, v):
    arm, model, data = engines
    data.qpos[:] = q
    data.qvel[:] = v
    mujoco.mj_forward(model, data)
    M_mj = np.zeros((3, 3))
    if hasattr(data, "qM"):  # MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, M_mj, data.qM)
    else:  # MuJoCo 4: mj_fullM(m, d, dst)
        mujoco.mj_fullM(model, data, M_mj)
    M_pin = arm.mass_matrix(q)
    np.testing.assert_allclose(M_pin, M_mj, rtol=1e-7, atol=1e-8)
    bias_pin = pin.nonLinearEffects(arm.model, arm.model.createData(), q, v)
    np.testing.assert_allclose(bias_pin, data.qfrc_bias, rtol=1e-7, atol=1e-7)


# --------------------------------------------------------------------------
# Closed loop: a whole run of the paper arm around mujoco.mj_step, written
# here from the paper's equations (no pinvsc kernel), against pinvsc.simulate.
# --------------------------------------------------------------------------

RTOL_CLOSED_LOOP = 0.02  # e_w,max and E agree within 2 %
# MuJoCo steps per plant step of pinvsc (h_mj = T_s / substeps / refine). Sign
# control chatters at the sample rate: with the back-EMF frozen over a step,
# MuJoCo's e_w,max needs h/2 to converge (0.7 % off at h, 0.05 % at h/2).
# Sign's E is a statistic of the chatter: MuJoCo's (exact positive part of
# U I) sits ~0.55 % below pinvsc's at the arm's plant step, which takes the
# trapezoidal rule of max(U I, 0) on steps where I changes sign; pinvsc's own
# E converges to MuJoCo's as its step shrinks (substeps 20: 95.53 J).
MJ_REFINE = {"sat": 1, "sign": 2}


def _stack(items, name):
    return np.array([float(getattr(it, name)) for it in items])


def _positive_work(U, a, c, I0, I1, tau, dt):
    """Exact int_0^dt max(U I(s), 0) ds for I(s) = a + c exp(-s / tau), per joint.

    I is monotone over the step, so it changes sign at most once, at
    s* = tau ln(-c / a); each part keeps the sign of U I and is integrated exactly.
    """
    E = np.exp(-dt / tau) if tau > 0 else 0.0
    total = a * dt + c * tau * (1.0 - E)  # int_0^dt I ds
    if I0 * I1 >= 0.0 or a == 0.0:
        return max(U * total, 0.0)
    s_star = tau * np.log(-c / a)  # 0 < s* < dt
    first = a * s_star + tau * I0  # int_0^s* I ds (c exp(-s*/tau) = -a)
    return max(U * first, 0.0) + max(U * (total - first), 0.0)


def _mujoco_closed_loop(arm, ref, vsc, initial_state, t_record, *, refine=1,
                        torque_constant_scale=1.0):
    """The paper arm under ``vsc`` simulated by MuJoCo (RK4), the loop written here.

    Digital controller every T_s (zero-order hold, delay d samples, holding
    voltage R I0 before the first computed voltage arrives); between MuJoCo
    steps the armature current is the exact exponential solution of
    ``L dI/dt = U - R I - K_e N qd`` with the back-EMF frozen at the step's
    start, and the joint torque ``N K_t Ibar`` (``Ibar`` its mean over the
    step) is MuJoCo's ``qfrc_applied``; friction ``b(qd)`` is a passive-force
    callback, so RK4 evaluates it at each stage. Returns e_w,max [mm] (at the
    instants ``t_record``) and E (eq. 12) [J].
    """
    st = arm.sim_settings
    ts, delay, substeps = float(st.sample_period), int(st.delay), int(st.substeps)
    horizon = ref.duration if st.horizon is None else float(st.horizon)
    M = int(round(horizon / ts))
    dt = ts / substeps / refine

    D, F = arm.drives, arm.frictions
    N, R, L = _stack(D, "gear_ratio"), _stack(D, "resistance"), _stack(D, "inductance")
    Kt = _stack(D, "torque_constant") * torque_constant_scale
    Ke, Umax = _stack(D, "back_emf_constant"), _stack(D, "voltage_limit")
    bv, fc, fs = _stack(F, "viscous"), _stack(F, "coulomb"), _stack(F, "static")
    vs, veps = _stack(F, "stribeck_velocity"), _stack(F, "regularization_velocity")
    n = len(D)
    lam, gamma, ks, delta = (np.broadcast_to(np.asarray(getattr(vsc, g), float), (n,))
                             for g in ("lam", "gamma", "k_sigma", "delta"))
    tau = L / R  # electrical time constants
    E = np.array([np.exp(-dt / tj) if tj > 0 else 0.0 for tj in tau])
    mean_factor = np.array([-np.expm1(-dt / tj) * tj / dt if tj > 0 else 0.0 for tj in tau])

    model = mujoco.MjModel.from_xml_string(_paper_mjcf(arm))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.timestep = dt
    data = mujoco.MjData(model)
    site = model.site("tool").id
    # the MJCF is built from the URDF file: it must still be the arm's (it is being recalibrated)
    q0 = np.asarray(initial_state["q"], float).reshape(-1)
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    M_mj = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, M_mj, data.qM)
    else:
        mujoco.mj_fullM(model, data, M_mj)
    np.testing.assert_allclose(M_mj, arm.mass_matrix(q0), rtol=1e-7, atol=1e-8,
                               err_msg="the URDF changed since the arm was loaded")

    def friction(m, d):  # viscous + Stribeck/Coulomb, tanh-regularised
        v = d.qvel
        x = v / vs
        d.qfrc_passive[:] -= bv * v + (fc + (fs - fc) * np.exp(-x * x)) * np.tanh(v / veps)

    t_samples = np.arange(M + 1) * ts
    r = ref.sample(t_samples)
    theta_r, theta_rd = r["theta"], r["theta_d"]
    record_at = {int(k): i for i, k in enumerate(np.rint(np.asarray(t_record) / ts).astype(int))}
    assert max(record_at) == M and len(record_at) == len(t_record)
    q_rec = np.empty((len(t_record), n))

    data.qpos[:] = q0
    data.qvel[:] = np.asarray(initial_state["qd"], float).reshape(-1)
    I = np.array(initial_state["current"], dtype=float).reshape(-1)
    pending = [R * I] * delay  # voltages computed but not applied yet, oldest first
    energy = np.zeros(n)
    mujoco.set_mjcb_passive(friction)
    try:
        for k in range(M + 1):
            q, v = data.qpos.copy(), data.qvel.copy()
            e = theta_r[k] - N * q
            ed = theta_rd[k] - N * v
            sigma = ks * (lam * e + ed)
            u1 = gamma * (np.sign(sigma) if vsc.switch == "sign" else np.clip(sigma / delta, -1.0, 1.0))
            U = np.clip(u1 + ks * lam * ed, -Umax, Umax)
            if delay:
                pending.append(U)
                U = pending.pop(0)
            if k in record_at:
                q_rec[record_at[k]] = q
            if k == M:
                break
            for _ in range(substeps * refine):
                i_ss = (U - Ke * N * data.qvel) / R  # back-EMF frozen over the step
                c = I - i_ss
                I_end = i_ss + c * E
                data.qfrc_applied[:] = N * Kt * (i_ss + c * mean_factor)
                for j in range(n):
                    energy[j] += _positive_work(U[j], i_ss[j], c[j], I[j], I_end[j], tau[j], dt)
                mujoco.mj_step(model, data)
                I = I_end
    finally:
        mujoco.set_mjcb_passive(None)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(I))

    x_ref = ref.sample(np.asarray(t_record))["x"]
    tool = np.empty_like(x_ref)
    for i, qi in enumerate(q_rec):
        data.qpos[:] = qi
        mujoco.mj_kinematics(model, data)
        tool[i] = data.site_xpos[site]
    ew = np.linalg.norm(tool - x_ref, axis=1)
    return {"ew_max_mm": float(ew.max() * 1e3), "energy_J": float(energy.sum()),
            "energy_per_motor_J": energy}


@pytest.fixture(scope="module")
def paper_arm_and_ref():
    arm = pinvsc.load_paper_arm()
    return arm, pinvsc.paper_reference(arm)


@pytest.fixture(scope="module")
def pinvsc_runs(paper_arm_and_ref):
    """pinvsc.simulate of the paper's non-optimal gains, by switch (run on demand)."""
    arm, ref = paper_arm_and_ref
    runs = {}

    def run(switch):
        if switch not in runs:
            runs[switch] = pinvsc.simulate(arm, ref, pinvsc.paper_vsc(switch))
        return runs[switch]

    return run


def test_tool_site_is_pinocchio_tool_frame(paper_arm_and_ref):
    arm, _ = paper_arm_and_ref
    model = mujoco.MjModel.from_xml_string(_paper_mjcf(arm))
    data = mujoco.MjData(model)
    for q in np.random.default_rng(1).uniform(-3.0, 3.0, (20, 3)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(data.site_xpos[model.site("tool").id], arm.tool_position(q), atol=1e-12)


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("switch", ["sat", "sign"])
def test_closed_loop_matches_mujoco(paper_arm_and_ref, pinvsc_runs, switch):
    arm, ref = paper_arm_and_ref
    res = pinvsc_runs(switch)
    ours = res.metrics()
    assert not ours["diverged"]
    mj = _mujoco_closed_loop(arm, ref, res.controller, res.initial_state, res.t,
                             refine=MJ_REFINE[switch])
    msg = (f"{switch}: pinvsc e_w,max {ours['ew_max_mm']:.5f} mm, E {ours['energy_J']:.4f} J; "
           f"MuJoCo {mj['ew_max_mm']:.5f} mm, {mj['energy_J']:.4f} J "
           f"({100 * _rel(mj['ew_max_mm'], ours['ew_max_mm']):.4f} %, "
           f"{100 * _rel(mj['energy_J'], ours['energy_J']):.4f} %)")
    print(msg)
    assert _rel(mj["ew_max_mm"], ours["ew_max_mm"]) < RTOL_CLOSED_LOOP, msg
    assert _rel(mj["energy_J"], ours["energy_J"]) < RTOL_CLOSED_LOOP, msg


def test_closed_loop_check_can_fail(paper_arm_and_ref, pinvsc_runs):
    """A drive constant 5 % off in the MuJoCo loop must be caught by the 2 % check."""
    arm, ref = paper_arm_and_ref
    res = pinvsc_runs("sat")
    ours = res.metrics()
    wrong = _mujoco_closed_loop(arm, ref, res.controller, res.initial_state, res.t,
                                refine=MJ_REFINE["sat"], torque_constant_scale=1.05)
    off = max(_rel(wrong["ew_max_mm"], ours["ew_max_mm"]), _rel(wrong["energy_J"], ours["energy_J"]))
    print(f"K_t +5 %: e_w,max {wrong['ew_max_mm']:.5f} mm, E {wrong['energy_J']:.4f} J, worst {100 * off:.2f} % off")
    assert off > RTOL_CLOSED_LOOP, (ours["ew_max_mm"], ours["energy_J"], wrong)
