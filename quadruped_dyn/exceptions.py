"""The project's own exception hierarchy.

Every error raised on bad input derives from :class:`QuadrupedDynError`. The subclasses carry the
offending data as attributes, and their messages echo the bad value and say what is valid, so that a
caller can both show a one-line message and react programmatically.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

__all__ = [
    "ClusterFailed",
    "InfeasibleContact",
    "InvalidInput",
    "InvalidMJCF",
    "InvalidURDF",
    "QuadrupedDynError",
    "QuadrupedDynWarning",
    "SingularConfiguration",
    "SolverError",
    "UnknownFrame",
    "UnknownGait",
    "UnknownJoint",
    "UnknownLeg",
    "UnknownMetaKey",
    "UnknownName",
    "UnknownRobot",
    "UnreachableTarget",
    "WriteFailed",
]


class QuadrupedDynError(Exception):
    """Base class of every error this project raises on purpose.

    Its instances pickle with their message and attributes: an error raised in a sweep's worker
    process reaches the sweep as itself. (The subclasses take named arguments, which the default
    unpickling of an exception does not pass back, so a worker's error broke the process pool.)
    """

    def __reduce__(self) -> tuple[Any, ...]:
        return _rebuild, (type(self), self.args, dict(self.__dict__))


def _rebuild(cls: type[QuadrupedDynError], args: tuple[Any, ...], state: dict[str, Any]) -> Any:
    """An unpickled :class:`QuadrupedDynError`: its class, message and attributes."""
    exc = cls.__new__(cls)
    Exception.__init__(exc, *args)
    exc.__dict__.update(state)
    return exc


class InvalidInput(QuadrupedDynError, ValueError):
    """An argument has a wrong shape, dtype, a non-finite value, or is out of range.

    Attributes:
        name: The argument's name.
        problem: What is wrong with it, and what would be valid.
    """

    def __init__(self, name: str, problem: str):
        self.name = name
        self.problem = problem
        super().__init__(f"invalid {name}: {problem}")


class InvalidURDF(QuadrupedDynError):
    """A robot description is missing, unreadable, malformed, unsafe or physically invalid.

    Attributes:
        path: The file (or ``"<string>"``).
        problem: What is wrong with it.
    """

    def __init__(self, path: str, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"invalid URDF {self.path}: {problem}")


class InvalidMJCF(QuadrupedDynError):
    """An MJCF (MuJoCo XML) robot description is missing, unreadable, malformed or unsafe.

    Attributes:
        path: The file.
        problem: What is wrong with it.
    """

    def __init__(self, path: str, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"invalid MJCF {self.path}: {problem}")


class UnknownName(QuadrupedDynError, KeyError):
    """A name that is not among the valid ones.

    Attributes:
        kind: What kind of name (``"leg"``, ``"frame"``, ...).
        name: The unknown name.
        available: The valid names.
    """

    kind = "name"

    def __init__(self, name: str, available: Iterable[str]):
        self.name = name
        self.available = tuple(available)
        shown = ", ".join(self.available[:40])
        more = f", ... ({len(self.available)} in all)" if len(self.available) > 40 else ""
        super().__init__(f"unknown {self.kind} {name!r}; valid: {shown}{more}")

    def __str__(self) -> str:  # KeyError would add quotes around the message
        return str(self.args[0])


class UnknownFrame(UnknownName):
    """A frame name that is not in the robot model."""

    kind = "frame"


class UnknownLeg(UnknownName):
    """A leg name that is not one of the robot's legs."""

    kind = "leg"


class UnknownJoint(UnknownName):
    """A joint name that is not in the robot model (or not actuated)."""

    kind = "joint"


class UnknownGait(UnknownName):
    """A gait name that the planners do not know."""

    kind = "gait"


class UnknownMetaKey(UnknownName):
    """A key that a trajectory's metadata does not hold."""

    kind = "meta key"


class UnknownRobot(UnknownName):
    """A robot name that is neither in the registry nor a readable URDF file."""

    kind = "robot"


class SingularConfiguration(QuadrupedDynError):
    """The contact Jacobian of the stance legs is rank deficient (a stretched or singular leg).

    Attributes:
        leg: The stance leg whose own Jacobian block is the worst conditioned.
        sigma_min: Its smallest singular value (relative to the largest one of E).
    """

    def __init__(self, leg: str, sigma_min: float, detail: str = ""):
        self.leg = leg
        self.sigma_min = float(sigma_min)
        extra = f"; {detail}" if detail else ""
        super().__init__(
            f"singular stance configuration: leg {leg} has smallest relative singular value "
            f"{self.sigma_min:.3e} in the contact Jacobian E{extra}"
        )


class UnreachableTarget(QuadrupedDynError):
    """Inverse kinematics found no (non-singular) solution for a foot target.

    Attributes:
        leg: The leg.
        time: The sample time [s] (``nan`` if not part of a trajectory).
        target: The target foot position in the world frame [m], shape (3,).
        reason: Why the target is not reached.
    """

    def __init__(self, leg: str, time: float, target: Iterable[float], reason: str):
        self.leg = leg
        self.time = float(time)
        self.target = tuple(float(x) for x in target)
        self.reason = reason
        tx = ", ".join(f"{x:.4f}" for x in self.target)
        super().__init__(
            f"leg {leg} cannot reach foot target ({tx}) m at t = {self.time:.4f} s: {reason}"
        )


class InfeasibleContact(QuadrupedDynError):
    """The contact conditions cannot be met (raised only where the caller asked for strictness).

    Attributes:
        sample: Sample index (``-1`` for a single solve).
        condition: The violated condition (``"unilateral"``, ``"friction"``, ``"cop_x"``, ...).
        leg: The leg concerned (``""`` when not leg specific).
        value: The violation [N or N·m], positive.
    """

    def __init__(self, sample: int, condition: str, leg: str, value: float):
        self.sample = int(sample)
        self.condition = condition
        self.leg = leg
        self.value = float(value)
        where = f" at sample {sample}" if sample >= 0 else ""
        leg_txt = f" on leg {leg}" if leg else ""
        super().__init__(
            f"infeasible contact{where}: condition {condition!r}{leg_txt} violated by {value:.4g}"
        )


class SolverError(QuadrupedDynError):
    """A numerical solver failed for a reason other than infeasibility."""


class WriteFailed(QuadrupedDynError):
    """The operating system refused to write an output file (full disk, read-only folder, ...).

    Writes are atomic (:func:`quadruped_dyn.fileio.atomic_write`): an existing file at that
    path is unchanged and no partial file is left; an append-only journal keeps the records
    written before. The message ends with what was kept (``kept``).

    Attributes:
        path: The output file.
        reason: The operating system's reason.
    """

    def __init__(
        self, path: object, reason: str, kept: str = "an existing file is unchanged"
    ) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"cannot write {self.path}: {reason} ({kept})")


class ClusterFailed(QuadrupedDynError):
    """A Dask scheduler could not be reached, or was lost while a sweep ran.

    The points finished before are kept in the sweep journal; a rerun computes the others.

    Attributes:
        address: The scheduler's address.
        problem: What went wrong.
    """

    def __init__(self, address: str, problem: str) -> None:
        self.address = str(address)
        self.problem = problem
        super().__init__(f"Dask scheduler {self.address}: {problem}")


class QuadrupedDynWarning(UserWarning):
    """Something was dropped or recomputed on purpose, and the user should know.

    For example a sweep journal record that failed its checksum, or a robot mesh not found.
    """
