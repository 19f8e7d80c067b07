"""What every command starts from: the scenario with the flags applied, and the choices they share."""

from __future__ import annotations

import contextlib
import json
import sys
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from pinvsc.errors import ScenarioError
from pinvsc.io import check_output_dir, refuse_inputs  # noqa: F401 (the commands' output checks, with the setup)


# flag -> scenario field it overrides
FLAG_FIELDS = {"lam": "controller.lam", "gamma": "controller.gamma", "k_sigma": "controller.k_sigma",
               "delta": "controller.delta", "sample_period": "simulation.sample_period",
               "substeps": "simulation.substeps", "delay": "simulation.delay", "horizon": "simulation.horizon",
               "dynamics_every": "simulation.dynamics_every", "hold": "path.hold"}


def _parse_set(item: str) -> tuple[str, object]:
    key, sep, text = item.partition("=")
    if not sep or "." not in key:
        raise ScenarioError(f"--set {item!r}: give SECTION.KEY=VALUE, e.g. --set path.duration=2.0")
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        value = text  # a bare word is text
    except RecursionError:
        raise ScenarioError(f"--set {key.strip()}=...: the value nests lists or tables far deeper than a scenario "
                            "takes", key="--set") from None
    return key.strip(), value


def xacro_flags(items) -> dict[str, str]:
    """``--xacro-arg NAME:=VALUE`` flags as a mapping (a repeated name: the last one)."""
    out = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name.strip():
            raise ScenarioError(f"--xacro-arg {item!r}: give NAME:=VALUE, e.g. --xacro-arg prefix:=left_")
        out[name.strip()] = value
    return out


def overrides(args) -> dict:
    """The scenario fields the flags of ``args`` set (``"section.key" -> value``)."""
    out = {}
    if getattr(args, "urdf", None):
        p = Path(args.urdf)
        out["arm.urdf"] = str(p.resolve()) if p.exists() else args.urdf
    if getattr(args, "tool_frame", None):
        out["arm.tool_frame"] = args.tool_frame
    for flag, key in FLAG_FIELDS.items():
        if getattr(args, flag, None) is not None:
            out[key] = getattr(args, flag)
    if getattr(args, "switch", None) in ("sat", "sign"):
        out["controller.switch"] = args.switch
    for item in getattr(args, "set", []):
        key, value = _parse_set(item)
        out[key] = value
    return out


@dataclass
class Setup:
    """What a command runs: the scenario and the objects built from it.

    ``settings`` and ``sensor`` are :func:`pinvsc.simulate`'s (and every
    analysis'): the arm's own settings with the scenario's ``[simulation]``,
    and its ``[sensor]`` (None: the perfect sensor).
    """

    scenario: object
    arm: object
    ref: object
    controller: object
    settings: object
    sensor: object
    paper: bool
    controller_file: str | None = None  # --controller FILE: the controller came from it
    inputs: list = field(default_factory=list)  # (what, path) of every file the command reads

    @property
    def run(self) -> dict:
        """``settings=`` and ``sensor=``, the keywords of every simulating call."""
        return {"settings": self.settings, "sensor": self.sensor}

    @property
    def plugins(self):
        """The user code the command line opted into (``--plugin``, :class:`pinvsc.optin.OptIn`)."""
        return self.scenario.plugins

    def refuse_outputs(self, outputs, flag: str = "--out") -> None:
        """The one check every command makes of what it will write: no output is one of its inputs
        (:func:`pinvsc.io.refuse_inputs`: the scenario, URDF, meshes, CSV, controller files, user code)."""
        refuse_inputs(outputs, self.inputs, flag)


def file_controller(args, arm, plugins=None):
    """The controller of ``--controller FILE`` (None without it), checked against the arm."""

    path = getattr(args, "controller_file", None)
    if path is None:
        return None
    gains = [f"--{f.replace('_', '-')}" for f in ("lam", "gamma", "k_sigma", "delta") if getattr(args, f, None) is not None]
    gains += [f"--set {item}" for item in getattr(args, "set", []) if item.strip().startswith("controller.")]
    if gains:
        raise ScenarioError(f"{', '.join(gains)} and --controller {path!r} both set the controller; give one")
    return controller_from_file(path, arm, plugins=plugins)[1]


def controller_files(args) -> list[str]:
    """The controller files of ``args``: ``--controller FILE`` (one, or repeated: robustness, pareto)."""
    given = getattr(args, "controller_file", None)
    return ([given] if given else []) + list(getattr(args, "controller", None) or [])


def scenario_from_args(args) -> Setup:
    """The scenario of ``args`` (the given file, else the bundled paper scenario) with its flags applied,
    read and checked once, then built: the arm (its URDF read once), the reference and the settings.
    User code loads only from what ``--plugin`` names (:mod:`pinvsc.optin`)."""
    from pinvsc.optin import opt_in
    from pinvsc.scenario.files import load_scenario
    from pinvsc.scenario.schema import bundled_scenario

    paper = args.scenario is None
    allowed = opt_in(getattr(args, "plugins", None) or None)
    sc = load_scenario(bundled_scenario() if paper else args.scenario, overrides(args), plugins=allowed)
    inputs = sc.input_files() + [("controller file", Path(p)) for p in controller_files(args)]
    arm = sc.build_arm()
    from_file = file_controller(args, arm, allowed)  # before the reference: a wrong file fails fast
    ref = sc.build_reference(arm)
    ctl = sc.controller if from_file is None else from_file
    return Setup(sc, arm, ref, ctl, sc.sim_settings(arm), sc.sensor, paper, getattr(args, "controller_file", None),
                 inputs)


def warn_limits(arm, metrics, label: str = "") -> None:
    from pinvsc.model.limits import limit_violations

    for text in limit_violations(arm, metrics):
        print(f"pinvsc: warning: {label}{text}", file=sys.stderr)


def switches_of(setup: Setup, switch: str | None) -> list[str | None]:
    from pinvsc.control import VSC

    if not isinstance(setup.controller, VSC):
        if switch is not None:
            raise ScenarioError(f"--switch applies to the VSC; the scenario's controller is "
                                f"{type(setup.controller).__name__}")
        return [None]
    if switch == "both" or (switch is None and setup.paper and setup.controller_file is None):
        return ["sat", "sign"]
    return [switch or setup.controller.switch]


@contextlib.contextmanager
def executor_for(address: str | None):
    if address is None:
        yield None
        return
    from pinvsc.tuning.parallel import dask_executor

    with dask_executor(address) as ex:
        yield ex


def controller_from_description(d: dict, where: str, plugins=None):
    """A controller from its :meth:`~pinvsc.control.Controller.describe` dict, errors naming ``where``;
    a user's class only from the code ``plugins`` opts into (:func:`pinvsc.optin.opt_in`)."""
    from pinvsc.control import from_description
    from pinvsc.errors import PinvscError

    try:
        return from_description(d, plugins=plugins)
    except PinvscError as exc:
        raise ScenarioError(f"{where}: {exc}", key=getattr(exc, "name", None)) from exc


def check_fits(ctl, arm, where: str) -> None:
    """A :class:`ScenarioError` naming ``where`` if a per-joint parameter's length is not the arm's joint count."""
    import numpy as np

    n = arm.nv
    for name in ctl.params:
        shape = np.shape(getattr(ctl, name))
        if (len(shape) == 1 and shape[0] != n) or (len(shape) == 2 and shape[1] not in (1, n)):
            size = shape[0] if len(shape) == 1 else shape[1]
            raise ScenarioError(f"{where}: the controller's {name} has {size} per-joint values but the arm "
                                f"has {n} joints (a controller for another arm?)")


def controller_from_file(path: str, arm=None, flag: str = "--controller", plugins=None):
    """``(name, controller)`` from an ``optimize --out`` JSON or a scenario's ``[controller]``.

    With ``arm``, the controller's per-joint parameters must have its joint count. The file names
    registered classes only, unless ``plugins`` (``--plugin``) opts into the code it names.
    """
    from pinvsc import checks
    from pinvsc.errors import PinvscError

    p = Path(path)
    where = f"{flag} {path!r}"
    if not p.is_file():
        raise ScenarioError(f"{where}: no such file", file=path)
    if p.suffix == ".toml":
        from pinvsc.scenario.files import load_scenario

        try:
            ctl = load_scenario(p, plugins=plugins).controller
        except PinvscError as exc:
            raise ScenarioError(f"{where}: {exc}", file=path) from exc
    else:
        try:
            data = checks.parse_bounded(json.loads, p.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{where} is neither a scenario TOML (.toml) nor JSON that pinvsc reads ({exc}); "
                                "give an `optimize --out` JSON or a scenario TOML", file=path) from exc
        if not isinstance(data, dict) or "controller" not in data:
            raise ScenarioError(f"{where} is JSON without a 'controller' entry; give an `optimize --out` "
                                "JSON or a scenario TOML", file=path)
        ctl = controller_from_description(data["controller"], where, plugins)
    if arm is not None:
        check_fits(ctl, arm, where)
    return p.stem, ctl
