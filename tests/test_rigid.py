"""The compiled linearisation (pinvsc.sim.rigid) against Pinocchio's computeABADerivatives."""

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from numba import njit

import pinvsc
from pinvsc.sim import multirate, rigid
from pinvsc.sim.state import Linearisation

ROOT = Path(__file__).resolve().parents[1]
DRAKE = ROOT / "tests" / "data" / "drake_iiwa"
DRAKE_URDF = DRAKE / "drake_models" / "iiwa_description" / "urdf" / "iiwa14_no_collision.urdf"
# Relative to the largest entry of each result: the derivatives are exact, so the two agree to rounding
# (1e-14 on the Gen3, whose M^-1 spans six orders of magnitude), far inside this.
RTOL = 1e-10


@njit(cache=True)
def _linearise_all(lin):
    for k in range(lin.q0.shape[0]):
        rigid.linearise(lin, k)


def _compare(model: pin.Model, K: int = 40, seed: int = 0) -> None:
    """Random states (angles over a full turn, rates to 3 rad/s, torques to 20 N m): every run's a0, A_q,
    A_v and M^-1 against Pinocchio's, each to RTOL of its largest entry."""
    body = rigid.export(model)
    assert body is not None, rigid.unsupported(model)
    n = model.nv
    rng = np.random.default_rng(seed)
    lin = Linearisation(Minv=np.zeros((K, n, n)), Aq=np.zeros((K, n, n)), Av=np.zeros((K, n, n)),
                        a0=np.zeros((K, n)), q0=rng.uniform(-np.pi, np.pi, (K, n)), v0=rng.uniform(-3, 3, (K, n)),
                        tau0=rng.uniform(-20, 20, (K, n)), body=body, W=np.zeros(rigid.work_shape(K, n)))
    _linearise_all(lin)
    data = model.createData()
    for k in range(K):
        Aq, Av, Minv = (np.array(x) for x in pin.computeABADerivatives(model, data, lin.q0[k], lin.v0[k],
                                                                       lin.tau0[k]))
        for name, mine, ref in (("a0", lin.a0[k], data.ddq), ("A_q", lin.Aq[k], Aq), ("A_v", lin.Av[k], Av),
                                ("M^-1", lin.Minv[k], Minv)):
            np.testing.assert_allclose(mine, ref, rtol=0, atol=RTOL * np.abs(ref).max(), err_msg=f"{name}, run {k}")


def _scenario_model(name: str) -> pin.Model:
    return pinvsc.load_scenario(ROOT / "examples" / "arms" / name).build_arm().model


def test_paper_arm():
    _compare(pinvsc.load_paper_arm().model)


@pytest.mark.parametrize("scenario", ["ur5/ur5.toml", "gen3_6dof/gen3_6dof.toml", "so101/so101.toml"])
def test_example_arms(scenario):
    """UR5 (example-robot-data), Kinova Gen3 and SO-101 with their drives' armature."""
    model = _scenario_model(scenario)
    assert np.all(model.armature > 0)
    _compare(model)


def test_iiwa14():
    motor = pinvsc.DCMotor(gear_ratio=160, rotor_inertia=1.321e-4, resistance=0.3, inductance=3e-4,
                           torque_constant=0.1, back_emf_constant=0.1, voltage_limit=48)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        arm = pinvsc.Robot.from_urdf(DRAKE_URDF, tool_frame="iiwa_link_ee", drives=motor,
                                     package_dirs=[str(DRAKE.resolve())])
    assert arm.nv == 7
    _compare(arm.model)


def _tree(rng) -> pin.Model:
    """A branching tree of every supported joint type, random placements, inertias and armature (in
    depth-first order, as a URDF's: Pinocchio's derivatives take each subtree's columns as contiguous)."""
    model = pin.Model()
    joints = [pin.JointModelRX(), pin.JointModelPY(), pin.JointModelRevoluteUnaligned(*rng.normal(size=3)),
              pin.JointModelPrismaticUnaligned(*rng.normal(size=3)), pin.JointModelRZ(), pin.JointModelPX(),
              pin.JointModelRY(), pin.JointModelPZ()]
    parents = [0, 1, 2, 3, 2, 0, 6, 6]
    for i, (jm, parent) in enumerate(zip(joints, parents)):
        if "Unaligned" in jm.shortname():
            axis = np.asarray(jm.axis, dtype=float)
            jm.axis = axis / np.linalg.norm(axis)
        placement = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3) * 0.3)
        jid = model.addJoint(parent, jm, placement, f"j{i}")
        L = rng.normal(size=(3, 3))
        model.appendBodyToJoint(jid, pin.Inertia(rng.uniform(0.5, 3), rng.normal(size=3) * 0.2,
                                                 L @ L.T * 0.05 + 0.01 * np.eye(3)), pin.SE3.Identity())
    model.armature = rng.uniform(0.0, 0.5, model.nv)
    model.gravity = pin.Motion(np.array([0.3, -0.2, -9.81]), np.zeros(3))
    return model


def test_tree_of_revolute_and_prismatic_joints():
    model = _tree(np.random.default_rng(3))
    assert [model.joints[j].shortname() for j in range(1, model.njoints)] == [
        "JointModelRX", "JointModelPY", "JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned",
        "JointModelRZ", "JointModelPX", "JointModelRY", "JointModelPZ"]
    _compare(model)


def test_other_joints_are_left_to_pinocchio():
    model = pin.Model()
    jid = model.addJoint(0, pin.JointModelRX(), pin.SE3.Identity(), "a")
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    jid = model.addJoint(jid, pin.JointModelHZ(0.05), pin.SE3.Random(), "b")  # helical: nq = nv = 1
    model.appendBodyToJoint(jid, pin.Inertia.Random(), pin.SE3.Identity())
    assert "JointModelHZ" in rigid.unsupported(model)
    assert rigid.export(model) is None
    X = np.zeros((3, 2, model.nv))
    dyn = multirate.Dynamics(model, X, np.zeros((2, model.nv)))
    assert dyn.linear.body.shape[0] == 0  # the loop yields to Python, which asks Pinocchio
    dyn.evaluate()
    assert np.all(np.isfinite(dyn.linear.Minv))


def test_a_state_not_finite_gives_nan_not_an_error():
    model = pinvsc.load_paper_arm().model
    n = model.nv
    lin = Linearisation(Minv=np.zeros((1, n, n)), Aq=np.zeros((1, n, n)), Av=np.zeros((1, n, n)),
                        a0=np.zeros((1, n)), q0=np.full((1, n), np.inf), v0=np.full((1, n), np.nan),
                        tau0=np.zeros((1, n)), body=rigid.export(model), W=np.zeros(rigid.work_shape(1, n)))
    _linearise_all(lin)
    assert np.isnan(lin.a0).all()


def test_simulation_with_pinocchio_linearisation_agrees(arm, ref, monkeypatch):
    """The same runs with the linearisation from Python (Pinocchio, the fallback): equal to rounding."""
    ctl = pinvsc.VSC(lam=np.array([[10.0], [13.74]]), gamma=3.837, switch="sat")
    st = arm.sim_settings.replace(horizon=1.0)
    compiled = pinvsc.simulate(arm, ref, ctl, settings=st)
    monkeypatch.setattr(rigid, "export", lambda model: None)
    python = pinvsc.simulate(arm, ref, ctl, settings=st)
    for name in ("q", "qd", "current"):
        scale = np.abs(python.traces[name]).max()
        np.testing.assert_allclose(compiled.traces[name], python.traces[name], rtol=0, atol=1e-9 * scale,
                                   err_msg=name)
    np.testing.assert_allclose(compiled.energy_J, python.energy_J, rtol=1e-9)
