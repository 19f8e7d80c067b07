"""Exceptions raised by pinvsc.

Every error the library raises on bad input is a :class:`PinvscError`. Each
subclass names the element at fault (a file, a joint, a frame, a parameter)
and, where there is a closed set of valid choices, lists them.

What an error knows beyond its sentence it keeps as attributes (``name``,
``value``, ``choices``, ``file``, ``section``, ``key`` ...), None where the
raiser did not know it, so that a caller reads fields instead of parsing the
message; the message is the one the user reads. A wrapping error keeps the
error it wraps as ``__cause__`` (``raise ... from exc``).
"""

from __future__ import annotations

from collections.abc import Iterable


class PinvscError(Exception):
    """Base class of every error pinvsc raises on purpose."""


SHOWN_CHARACTERS = 200  # a value echoed in a message is cut to this many characters of its repr


def shown(value: object, limit: int = SHOWN_CHARACTERS) -> str:
    """``repr(value)``, cut to ``limit`` characters with the full length said: an error echoes what it got,
    never 10 MB of it (a long string is named by its key and its size instead)."""
    text = repr(value)
    if len(text) <= limit:
        return text
    size = f" ({len(value)} characters)" if isinstance(value, str) else f" ({len(text)} characters as text)"
    return text[:limit] + "..." + size


def _choices(valid: Iterable[object]) -> str:
    return ", ".join(shown(v) for v in valid)


class RobotFileError(PinvscError):
    """A robot description file is missing, unreadable or malformed.

    Attributes:
        file: the file at fault (a path string), or None when not known.
    """

    def __init__(self, *args, file: str | None = None):
        super().__init__(*args)
        self.file = file


class PackageNotFound(RobotFileError):
    """A ROS package (``package://PKG``, ``$(find PKG)``) is in none of the package folders."""


class JointLimitError(PinvscError):
    """A joint has no (or an invalid) position, velocity or effort limit."""


def _rebuilt(cls, message: str, state: dict):
    # unpickling target of the errors with richer __init__ (process pools send them back)
    err = Exception.__new__(cls)
    Exception.__init__(err, message)
    err.__dict__.update(state)
    return err


class _Picklable:
    """Errors whose ``__init__`` takes more than the message pickle as (class, message, attributes)."""

    def __reduce__(self):
        return (_rebuilt, (type(self), str(self), dict(self.__dict__)))


class XacroExpressionError(_Picklable, RobotFileError):
    """An expression of a xacro file (``${...}``, ``$(eval ...)``) is refused, or fails.

    Attributes:
        file: the file the expression is in (an included file, or the one loaded).
        expression: the expression, as xacro gave it to be evaluated.
        reason: what is not allowed (``refused``), or the evaluation's error.
        refused: True when pinvsc's evaluator did not run it (it uses what is
            not allowed, docs/bring-your-own-arm.md), False when it ran and failed.
    """

    def __init__(self, message: str, file: str | None, expression: str, reason: str, refused: bool):
        super().__init__(message, file=file)
        self.expression, self.reason, self.refused = expression, reason, refused


class XacroArgumentMissing(_Picklable, RobotFileError):
    """A xacro file uses a substitution argument (``$(arg NAME)``) that has no value.

    Attributes:
        file: the file loaded.
        argument: the argument's name.
        arguments: ``name -> default`` of the ``<xacro:arg>`` the file (and the
            included files that could be read) declare, in order.
        command: a command that expands the file with the argument given
            (``VALUE`` stands for its value).
    """

    def __init__(self, message: str, file: str, argument: str, arguments: dict, command: str):
        super().__init__(message, file=file)
        self.argument, self.arguments, self.command = argument, dict(arguments), command


class _NotFound(_Picklable, PinvscError):
    """A name that does not exist, with the names that do."""

    def __init__(self, what: str, name: str, existing: Iterable[str], kind: str):
        self.name = name
        existing = list(existing)
        super().__init__(f"{what} {shown(name)} does not exist in the model; {kind} that exist: {_choices(existing)}")
        self._existing = existing


class FrameNotFound(_NotFound):
    """A frame name does not exist in the model.

    Args:
        name: the frame asked for.
        frames: the frames that do exist.
    """

    def __init__(self, name: str, frames: Iterable[str]):
        super().__init__("frame", name, frames, "frames")
        self.frames = self._existing


class JointNotFound(_NotFound):
    """A joint name does not exist (or is not actuated) in the model."""

    def __init__(self, name: str, joints: Iterable[str], what: str = "joint"):
        super().__init__(what, name, joints, "joints")
        self.joints = self._existing


class DriveError(PinvscError):
    """Drive (DC motor and gear) data is missing or physically impossible.

    Attributes:
        joint: the joint whose drive is at fault, or None when not known.
        sources: where each drive value of that joint came from (field -> source); empty when not known
            (a dict either way, so that a caller can look in it without a test).
    """

    def __init__(self, *args, joint: str | None = None, sources: dict | None = None):
        super().__init__(*args)
        self.joint = joint
        self.sources = dict(sources) if sources is not None else {}


class ParameterError(PinvscError):
    """A parameter has a value outside its valid range.

    Attributes:
        name: the parameter at fault, or None when not known.
        value: the value it got (None when not known).
    """

    def __init__(self, *args, name: str | None = None, value: object = None):
        super().__init__(*args)
        self.name = name
        self.value = value


class ChoiceError(_Picklable, ParameterError):
    """A parameter takes one of a closed set of values and got another.

    Args:
        parameter: the parameter's name (kept as ``name``).
        value: the value it got.
        valid: the values it takes (kept as ``choices``).
    """

    def __init__(self, parameter: str, value: object, valid: Iterable[object]):
        choices = list(valid)
        super().__init__(f"{parameter}={shown(value)} is not valid; valid choices: {_choices(choices)}",
                         name=parameter, value=value)
        self.choices = choices

    @property
    def parameter(self) -> str:
        """The parameter's name (``name``; the older spelling)."""
        return self.name

    @property
    def valid(self) -> list:
        """The valid choices (``choices``; the older spelling)."""
        return self.choices


class TrajectoryError(PinvscError):
    """A reference trajectory cannot be followed (limits, workspace, singularity)."""


class OptimizationError(PinvscError):
    """An optimisation problem is ill-posed (bounds, layout, start point)."""


class HoldingError(DriveError):
    """The drives cannot hold the start posture against gravity."""


class LimitWarning(UserWarning):
    """A run asked more torque or current than the arm's limits allow."""


class MeshWarning(UserWarning):
    """A visual mesh is not drawn exactly as its file gives it (the message names the file and the fallback)."""


class ParameterWarning(UserWarning):
    """A valid parameter that makes a result to read with care (the VSC's switching term off, ITAE from
    too few recorded instants); the message names the parameter and what to change."""


class ScenarioError(PinvscError):
    """A scenario file (TOML) or a command-line override of it is wrong.

    Attributes:
        file: the scenario (or controller) file, or None (the defaults, a command-line override).
        section: the ``[section]`` at fault, or None.
        key: the key in that section (or the command-line flag), or None.
        value: the value given there (None when not known).
    """

    def __init__(self, *args, file: str | None = None, section: str | None = None, key: str | None = None,
                 value: object = None):
        super().__init__(*args)
        self.file, self.section, self.key, self.value = file, section, key, value


class NotOptedIn(_Picklable, ParameterError):
    """A file names Python code (a module, a source file) that the caller did not opt into.

    pinvsc runs no code on a file's own say-so: a scenario's ``"file.py:Class"`` and a description's
    ``class`` and ``source`` load code only when the command line's ``--plugin`` (the API's ``plugins=``)
    names it (docs/extending.md, "Loading a user's code").

    Attributes:
        name: the key that names the code (``source``, ``class``, ``[controller] type`` ...).
        value: the value given there.
        file: the Python file it names (None for a module name); module: the module it names (or None).
    """

    def __init__(self, *args, name: str | None = None, value: object = None, file: str | None = None,
                 module: str | None = None):
        super().__init__(*args, name=name, value=value)
        self.file, self.module = file, module


class ClusterError(PinvscError):
    """A Dask cluster cannot be used: dask missing, an address malformed or not answering."""


class ModelError(RobotFileError):
    """The URDF describes a physically impossible arm (a bad inertial, a duplicated transmission ...)."""


class ResourceError(ParameterError):
    """A run would need more memory (or time) than pinvsc's documented limit allows."""


class OutputError(PinvscError):
    """An output path cannot be written (a file where a folder is needed, no permission ...)."""


class ResumeError(PinvscError):
    """``--resume`` found a results file that is damaged or was made with other settings."""
