import numpy as np
import pytest

import pinvsc


@pytest.fixture(scope="session")
def arm():
    return pinvsc.load_paper_arm()


@pytest.fixture(scope="session")
def ref(arm):
    return pinvsc.paper_reference(arm)


@pytest.fixture(scope="session")
def paper_runs(arm, ref):
    """The paper's non-optimal gains, saturation and sign (full records)."""
    return {sw: pinvsc.simulate(arm, ref, pinvsc.paper_vsc(sw)) for sw in ("sat", "sign")}


@pytest.fixture(scope="session")
def falling(tmp_path_factory):
    """The paper arm with joint 1 limited to [1.0, 2.5] rad, its line, and a batch of two: the paper's
    gains, and zero gains (the arm falls out of the limits): ``(arm, reference, controller)``.

    Built once per session (a URDF and the line's inverse kinematics): tests read it, never mutate it
    (derive a new arm with ``perturbed`` or a new controller with ``replace`` instead)."""
    text = pinvsc.paper_arm_urdf().read_text().replace(
        '<limit lower="-3.1416" upper="3.1416" velocity="2.0" effort="40.0"/>',
        '<limit lower="1.0" upper="2.5" velocity="2.0" effort="40.0"/>', 1)
    path = tmp_path_factory.mktemp("falling") / "tight.urdf"
    path.write_text(text)
    tight = pinvsc.Robot.from_urdf(path)
    ctl = pinvsc.VSC(lam=np.array([[13.74], [0.0]]), gamma=np.array([[3.837], [0.0]]), switch="sat")
    return tight, pinvsc.paper_reference(tight), ctl


@pytest.fixture
def rng():
    return np.random.default_rng(0)


def load_example(name: str):
    """An example script of examples/ as a module (its ``__main__`` part not run)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "examples" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def panda():
    """The Franka Panda of examples/panda_line.py (drives sized to its effort limits), its 10 cm line
    and its saturation VSC: ``(arm, reference, controller)``."""
    return load_example("panda_line").panda_setup()
