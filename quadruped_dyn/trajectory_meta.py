"""The metadata of a trajectory file, typed: :class:`TrajectoryMeta` (``docs/trajectory-file.md``).

A trajectory file's ``meta`` array is a JSON object. This module is its schema: one typed field
per key, the units and meaning of each, and the checks that a file's values must pass.
:meth:`TrajectoryMeta.from_json` turns the object into a :class:`TrajectoryMeta` (or raises
:class:`~quadruped_dyn.exceptions.InvalidInput` naming the key and what is valid);
:meth:`TrajectoryMeta.to_json` gives back exactly the same object, so that loading and saving a
file changes nothing:

* the **required** keys (:data:`REQUIRED_META_KEYS`) are always written, ``sole`` possibly null;
* the **optional** keys (:data:`OPTIONAL_META_KEYS`) are written when set. An optional key that a
  file holds as null is "not recorded" like an absent one (field ``None``) and is written back
  as null (:attr:`TrajectoryMeta.null_keys`); the planner writes ``hip_height`` null for its
  default height;
* any other key is kept as it is in :attr:`TrajectoryMeta.extra`.

The nested records are typed too: each entry of ``infeasible`` is a :class:`SampleViolation`,
and ``simulation`` (written by the Pinocchio replay and the MuJoCo simulation) is a
:class:`PinocchioReplayMeta` or a :class:`MujocoSimulationMeta`, chosen by its ``engine`` key
(:data:`SIMULATION_RECORDS`).

Numbers are normalised on construction: real-valued keys hold Python ``float``, integer keys
``int`` (an integral JSON number such as ``4.0`` is read as ``4``), lists become tuples.
"""

from __future__ import annotations

import json
import math
import reprlib
import warnings
from collections.abc import Mapping, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass, field, fields
from typing import Any, ClassVar, TypeGuard

import numpy as np

from quadruped_dyn.contact import CONDITIONS
from quadruped_dyn.exceptions import InvalidInput, UnknownMetaKey
from quadruped_dyn.robot import BASES, CONTACT_MODELS
from quadruped_dyn.solvers.base import OBJECTIVES

__all__ = [
    "MAX_META_DEPTH",
    "OPTIONAL_META_KEYS",
    "REQUIRED_META_KEYS",
    "SIMULATION_RECORDS",
    "MujocoSimulationMeta",
    "PinocchioReplayMeta",
    "SampleViolation",
    "SimulationMeta",
    "TrajectoryMeta",
]

#: Keys every trajectory file's meta holds (``docs/trajectory-file.md``).
REQUIRED_META_KEYS = (
    "urdf",
    "base",
    "contact_model",
    "legs",
    "foot_frames",
    "actuated_joints",
    "mu",
    "friction_facets",
    "sole",
    "coriolis",
    "objective",
    "weights",
    "gait",
    "period",
    "stride",
    "duty_factor",
    "solver",
)

#: Keys written by the planner and the simulations, absent from trajectories made otherwise.
OPTIONAL_META_KEYS = (
    "robot",
    "speed",
    "roll",
    "support",
    "samples_per_cycle",
    "cycles",
    "swing_height",
    "hip_height",
    "feasible",
    "infeasible",
    "simulation",
)

#: Deepest nesting of lists and objects accepted in a meta value (deeper JSON is refused).
MAX_META_DEPTH = 32

_KNOWN_KEYS = frozenset(REQUIRED_META_KEYS + OPTIONAL_META_KEYS)
_SHOW = reprlib.Repr()
_SHOW.maxstring = _SHOW.maxother = 40
_SHOW.maxlist = _SHOW.maxdict = 4
_SHOW.maxlevel = 2


def _bad(key: str, value: object, valid: str) -> InvalidInput:
    """The error for ``value`` at ``key``: one line, the value shown short, what is valid."""
    shown = f"{_SHOW.repr(value)} ({type(value).__name__})"
    return InvalidInput(f"meta key {key!r}", f"got {shown}; {valid}")


# ------------------------------------------------------------------------------ value checks
def _text(key: str, value: object, choices: Sequence[str] = (), *, empty: bool = False) -> str:
    if not isinstance(value, str) or (not value and not empty):
        raise _bad(key, value, "expected a " + ("string" if empty else "non-empty string"))
    if choices and value not in choices:
        raise _bad(key, value, f"valid: {', '.join(choices)}")
    return value


def _names(key: str, value: object) -> tuple[str, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence) or not value:
        raise _bad(key, value, "expected a non-empty list of distinct non-empty strings")
    if not all(isinstance(x, str) and x for x in value) or len(set(value)) != len(value):
        raise _bad(key, value, "expected a non-empty list of distinct non-empty strings")
    return tuple(value)


def _is_number(value: object) -> TypeGuard[int | float | np.integer | np.floating]:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _real(
    key: str,
    value: object,
    *,
    low: float | None = None,
    strict: bool = False,
    high: float = math.inf,
) -> float:
    """A finite real in ``[low, high)`` (``(low, high)`` if strict), as a float.

    Not :func:`quadruped_dyn.validation.real_in_range`: a meta value is a JSON value, so booleans
    and numeric strings (which ``float()`` would take) are refused; the error names the meta key.
    """
    span = "" if low is None else f" {'>' if strict else '>='} {low:g}"
    if high < math.inf:
        span += f" and < {high:g}"
    if not _is_number(value) or not math.isfinite(float(value)):
        raise _bad(key, value, f"expected a finite number{span}")
    x = float(value)
    if (low is not None and (x < low or (strict and x == low))) or x >= high:
        raise _bad(key, value, f"expected a finite number{span}")
    return x


def _integer(key: str, value: object, low: int) -> int:
    if not _is_number(value) or not math.isfinite(float(value)):
        raise _bad(key, value, f"expected an integer >= {low}")
    if float(value) != int(value) or int(value) < low:
        raise _bad(key, value, f"expected an integer >= {low}")
    return int(value)


def _flag(key: str, value: object) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise _bad(key, value, "expected true or false")
    return bool(value)


def _reals(key: str, value: object, n: int, *, low: float, strict: bool) -> tuple[float, ...]:
    if isinstance(value, str) or not isinstance(value, Sequence | np.ndarray):
        raise _bad(key, value, f"expected a list of {n} finite numbers")
    if len(value) != n:
        raise _bad(key, value, f"expected a list of {n} finite numbers, not {len(value)}")
    return tuple(_real(f"{key}[{i}]", x, low=low, strict=strict) for i, x in enumerate(value))


def _json_value(key: str, value: object, depth: int = 0) -> Any:
    """A deep copy of a JSON value (tuples become lists), nesting at most MAX_META_DEPTH."""
    if depth > MAX_META_DEPTH:
        raise InvalidInput(
            f"meta key {key!r}", f"nested deeper than {MAX_META_DEPTH} lists or objects"
        )
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if _is_number(value):
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, list | tuple):
        return [_json_value(key, x, depth + 1) for x in value]
    if isinstance(value, Mapping):
        if not all(isinstance(k, str) for k in value):
            raise _bad(key, value, "JSON object keys must be strings")
        return {k: _json_value(key, x, depth + 1) for k, x in value.items()}
    raise _bad(key, value, "expected a JSON value (null, bool, number, string, list, object)")


def _record(key: str, data: object, required: Sequence[str], optional: Sequence[str] = ()) -> None:
    """Check that a nested JSON object has exactly the record's keys."""
    if not isinstance(data, Mapping):
        raise _bad(key, data, f"expected an object with keys {', '.join(required)}")
    missing = [k for k in required if k not in data]
    unknown = sorted(str(k) for k in data if k not in required and k not in optional)
    if missing or unknown:
        what = f"missing {', '.join(missing)}" if missing else f"unknown {', '.join(unknown)}"
        raise InvalidInput(
            f"meta key {key!r}", f"{what}; valid keys: {', '.join((*required, *optional))}"
        )


# ------------------------------------------------------------------------------ nested records
@dataclass(frozen=True)
class SampleViolation:
    """One contact or torque condition violated at one sample (an entry of ``infeasible``).

    Attributes:
        sample: Sample index into the trajectory's arrays, >= 0.
        condition: One of ``unilateral``, ``friction``, ``cop_x``, ``cop_y``, ``torque_limit``,
            ``dynamics`` (:class:`~quadruped_dyn.contact.Violation`).
        leg: The leg concerned, one of ``legs``, or ``""`` when not leg specific.
        value: By how much the condition is violated [N for forces, N·m for moments and
            torques], finite and > 0.
        joint: For ``torque_limit``, the actuated joint, else ``""``.
    """

    sample: int
    condition: str
    leg: str
    value: float
    joint: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "sample", _integer("infeasible.sample", self.sample, 0))
        _text("infeasible.condition", self.condition, CONDITIONS)
        _text("infeasible.leg", self.leg, empty=True)
        _text("infeasible.joint", self.joint, empty=True)
        value = _real("infeasible.value", self.value, low=0.0, strict=True)
        object.__setattr__(self, "value", value)

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the file (keys sample, condition, leg, joint, value)."""
        return {
            "sample": self.sample,
            "condition": self.condition,
            "leg": self.leg,
            "joint": self.joint,
            "value": self.value,
        }

    @classmethod
    def from_json(cls, data: Mapping[str, Any], key: str = "infeasible") -> SampleViolation:
        """Read one ``infeasible`` entry (``joint`` may be absent: ``""``).

        Raises:
            InvalidInput: Not an object, missing or unknown keys, bad values.
        """
        _record(key, data, ("sample", "condition", "leg", "value"), ("joint",))
        try:
            return cls(**data)
        except InvalidInput as exc:
            raise InvalidInput(exc.name.replace("infeasible", key, 1), exc.problem) from None


@dataclass(frozen=True)
class PinocchioReplayMeta:
    """``simulation`` of a replay in Pinocchio's constrained dynamics (:mod:`quadruped_dyn.replay`).

    Attributes:
        method: Integration scheme, ``"rk4"`` or ``"euler"``.
        dt: Integration step [s], > 0.
    """

    engine: ClassVar[str] = "pinocchio"
    method: str
    dt: float

    def __post_init__(self) -> None:
        _text("simulation.method", self.method, ("euler", "rk4"))
        object.__setattr__(self, "dt", _real("simulation.dt", self.dt, low=0.0, strict=True))

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the file (keys engine, method, dt)."""
        return {"engine": self.engine, "method": self.method, "dt": self.dt}

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> PinocchioReplayMeta:
        """Read ``simulation`` with ``engine`` ``"pinocchio"``.

        Raises:
            InvalidInput: Missing or unknown keys, bad values.
        """
        _record("simulation", data, ("engine", "method", "dt"))
        return cls(method=data["method"], dt=data["dt"])


@dataclass(frozen=True)
class MujocoSimulationMeta:
    """``simulation`` of a MuJoCo contact simulation (:mod:`quadruped_dyn.mujoco_sim`).

    Attributes:
        mujoco_version: The MuJoCo version that ran it.
        base: MuJoCo base, ``"paper"`` (5 DoF) or ``"free"`` (6 DoF).
        timestep: Simulation step [s], > 0.
        mu: Floor friction coefficient used, > 0.
        kp: Joint PD stiffness per actuated joint [N·m/rad], shape (k,), >= 0.
        kd: Joint PD damping per actuated joint [N·m·s/rad], shape (k,), >= 0.
        fell: Whether the robot fell.
        fall_reason: Which fall criterion and when (``""`` if it did not fall).
    """

    engine: ClassVar[str] = "mujoco"
    mujoco_version: str
    base: str
    timestep: float
    mu: float
    kp: tuple[float, ...]
    kd: tuple[float, ...]
    fell: bool
    fall_reason: str

    def __post_init__(self) -> None:
        _text("simulation.mujoco_version", self.mujoco_version)
        _text("simulation.base", self.base, ("paper", "free", "fixed"))
        set_ = object.__setattr__
        set_(self, "timestep", _real("simulation.timestep", self.timestep, low=0.0, strict=True))
        set_(self, "mu", _real("simulation.mu", self.mu, low=0.0, strict=True))
        for name in ("kp", "kd"):
            gains = getattr(self, name)
            n = len(gains) if isinstance(gains, Sequence | np.ndarray) else -1
            set_(self, name, _reals(f"simulation.{name}", gains, n, low=0.0, strict=False))
        set_(self, "fell", _flag("simulation.fell", self.fell))
        _text("simulation.fall_reason", self.fall_reason, empty=True)

    def to_json(self) -> dict[str, Any]:
        """The JSON object of the file (the engine and every attribute)."""
        out: dict[str, Any] = {"engine": self.engine}
        for f in fields(self):
            val = getattr(self, f.name)
            out[f.name] = list(val) if isinstance(val, tuple) else val
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> MujocoSimulationMeta:
        """Read ``simulation`` with ``engine`` ``"mujoco"``.

        Raises:
            InvalidInput: Missing or unknown keys, bad values.
        """
        names = [f.name for f in fields(cls)]
        _record("simulation", data, ("engine", *names))
        return cls(**{k: data[k] for k in names})


#: A ``simulation`` record: how a simulated trajectory was made.
SimulationMeta = PinocchioReplayMeta | MujocoSimulationMeta

#: ``simulation`` records by their ``engine`` key.
SIMULATION_RECORDS: dict[str, type[PinocchioReplayMeta] | type[MujocoSimulationMeta]] = {
    "pinocchio": PinocchioReplayMeta,
    "mujoco": MujocoSimulationMeta,
}


def _simulation(data: object) -> SimulationMeta:
    if not isinstance(data, Mapping) or "engine" not in data:
        raise _bad("simulation", data, "expected an object with an 'engine' key")
    engine = data["engine"]
    if not isinstance(engine, str) or engine not in SIMULATION_RECORDS:
        raise _bad("simulation.engine", engine, f"valid: {', '.join(SIMULATION_RECORDS)}")
    return SIMULATION_RECORDS[engine].from_json(data)


# ------------------------------------------------------------------------------ the metadata
@dataclass(frozen=True)
class TrajectoryMeta:
    r"""What a trajectory is: robot, contact model, solver and walk (``docs/trajectory-file.md``).

    One attribute per key of the file's ``meta`` JSON. L is the number of legs (the columns of
    the trajectory's ``contact``), k the number of actuated joints (the columns of ``u``).

    Attributes:
        urdf: The robot's URDF file, relative to the repository root when inside it.
        base: Base joint model: ``"paper"`` (x, y, z, roll, pitch), ``"free_flyer"`` or
            ``"fixed"``.
        contact_model: ``"point"`` (fx, fy, fz), ``"paper"`` (fx, fy, fz, mx, my) or ``"flat"``
            (all six wrench components).
        legs: Leg names, shape (L,): the order of the ``contact`` columns and ``wrench`` rows.
        foot_frames: URDF frame name of each leg's foot (sole centre), shape (L,), same order.
        actuated_joints: URDF names of the actuated joints, shape (k,): the order of ``u``.
        mu: Friction coefficient μ of the floor [-], finite and > 0.
        friction_facets: Facets N of the inscribed friction pyramid, integer >= 3.
        sole: Sole half-lengths ``(hx, hy)`` along world x, y [m], both > 0, or ``None`` (no
            centre-of-pressure condition).
        coriolis: ``True``: exact Coriolis and centripetal terms; ``False``: the paper's
            assumption 4 (gravity only).
        objective: ``"torque"`` (minimise Σ u², eq. 26) or ``"joule"`` (Σ R (u / G K)², eq. 21).
        weights: The objective's per-joint weights W of ``uᵀ W u``, shape (k,), >= 0: ones
            (torque) or ``R / (G K)²`` [W/(N·m)²] (joule).
        gait: Gait name (``"trot"``, ``"pace"``, ``"crawl"``, ``"bound"``).
        period: Walking period T [s], > 0.
        stride: Stride S, the body's advance per stance [m], >= 0.
        duty_factor: Duty factor α, the stance fraction of the period, in (0, 1).
        solver: Name of the torque solver (``"proxsuite"``, ``"lagrange"``, ...).
        robot: Optional. The robot's name (registry name for registered robots).
        speed: Optional. Walking speed V_G = S / (α T) [m/s], >= 0.
        roll: Optional. Roll motion of the planner, ``"pendulum"``, ``"none"`` or ``"shift"``.
        support: Optional. Body height during support, ``"constant"`` or ``"galerkin"``.
        samples_per_cycle: Optional. Samples per period, integer >= 1.
        cycles: Optional. Number of periods the samples cover, integer >= 1.
        swing_height: Optional. Lift ΔH of a swinging foot [m], >= 0.
        hip_height: Optional. Height of the hip pitch axes above the floor [m], > 0; ``None``
            also for the planner's default, 0.85 × leg length (written as null).
        feasible: Optional. Whether every sample satisfies every condition.
        infeasible: Optional. Every violated condition of every infeasible sample (whose
            torques and wrenches are NaN); empty when feasible.
        simulation: Optional. How a simulated trajectory was made (Pinocchio replay, MuJoCo).
        null_keys: Optional keys that the file holds as null, written back as null (only those
            whose attribute is ``None`` are kept).
        extra: Keys this version does not know, with their JSON values, kept for a lossless
            load and save.

    Raises:
        InvalidInput: A wrong type or value, naming the key and what is valid; lists of
            different lengths (``foot_frames`` vs ``legs``, ``weights`` vs
            ``actuated_joints``); an ``infeasible`` leg or joint not among ``legs`` or
            ``actuated_joints``; ``feasible`` true with violations listed.
    """

    urdf: str
    base: str
    contact_model: str
    legs: tuple[str, ...]
    foot_frames: tuple[str, ...]
    actuated_joints: tuple[str, ...]
    mu: float
    friction_facets: int
    sole: tuple[float, float] | None
    coriolis: bool
    objective: str
    weights: tuple[float, ...]
    gait: str
    period: float
    stride: float
    duty_factor: float
    solver: str
    robot: str | None = None
    speed: float | None = None
    roll: str | None = None
    support: str | None = None
    samples_per_cycle: int | None = None
    cycles: int | None = None
    swing_height: float | None = None
    hip_height: float | None = None
    feasible: bool | None = None
    infeasible: tuple[SampleViolation, ...] | None = None
    simulation: SimulationMeta | None = None
    null_keys: frozenset[str] = frozenset()
    extra: dict[str, Any] = field(default_factory=dict, hash=False)

    # A meta is not a sequence: block the fallback iteration over __getitem__.
    __iter__ = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        _text("urdf", self.urdf)
        _text("base", self.base, BASES)
        _text("contact_model", self.contact_model, CONTACT_MODELS)
        for key in ("legs", "foot_frames", "actuated_joints"):
            set_(self, key, _names(key, getattr(self, key)))
        if len(self.foot_frames) != len(self.legs):
            raise _bad(
                "foot_frames", self.foot_frames, f"expected {len(self.legs)} names, one per leg"
            )
        set_(self, "mu", _real("mu", self.mu, low=0.0, strict=True))
        set_(self, "friction_facets", _integer("friction_facets", self.friction_facets, 3))
        if self.sole is not None:
            set_(self, "sole", _reals("sole", self.sole, 2, low=0.0, strict=True))
        set_(self, "coriolis", _flag("coriolis", self.coriolis))
        _text("objective", self.objective, OBJECTIVES)
        k = len(self.actuated_joints)
        set_(self, "weights", _reals("weights", self.weights, k, low=0.0, strict=False))
        _text("gait", self.gait)
        set_(self, "period", _real("period", self.period, low=0.0, strict=True))
        set_(self, "stride", _real("stride", self.stride, low=0.0))
        set_(
            self,
            "duty_factor",
            _real("duty_factor", self.duty_factor, low=0.0, strict=True, high=1.0),
        )
        _text("solver", self.solver)
        self._check_optional()
        self._check_bookkeeping()

    def _check_optional(self) -> None:
        set_ = object.__setattr__
        for key in ("robot", "roll", "support"):
            if getattr(self, key) is not None:
                _text(key, getattr(self, key))
        for key, strict in (("speed", False), ("swing_height", False), ("hip_height", True)):
            if getattr(self, key) is not None:
                set_(self, key, _real(key, getattr(self, key), low=0.0, strict=strict))
        for key in ("samples_per_cycle", "cycles"):
            if getattr(self, key) is not None:
                set_(self, key, _integer(key, getattr(self, key), 1))
        if self.feasible is not None:
            set_(self, "feasible", _flag("feasible", self.feasible))
        if self.infeasible is not None:
            if isinstance(self.infeasible, str | Mapping) or not isinstance(
                self.infeasible, Sequence
            ):
                raise _bad("infeasible", self.infeasible, "expected a list of violations")
            for i, entry in enumerate(self.infeasible):
                if not isinstance(entry, SampleViolation):
                    raise _bad(f"infeasible[{i}]", entry, "expected a SampleViolation")
                if entry.leg and entry.leg not in self.legs:
                    raise _bad(
                        f"infeasible[{i}].leg", entry.leg, f"valid: '', {', '.join(self.legs)}"
                    )
                if entry.joint and entry.joint not in self.actuated_joints:
                    raise _bad(
                        f"infeasible[{i}].joint", entry.joint, "valid: '' or an actuated joint"
                    )
            set_(self, "infeasible", tuple(self.infeasible))
            if self.feasible and self.infeasible:
                raise _bad("feasible", True, f"{len(self.infeasible)} violations are listed")
        sim = self.simulation
        if sim is not None:
            if not isinstance(sim, PinocchioReplayMeta | MujocoSimulationMeta):
                raise _bad(
                    "simulation", sim, "expected a PinocchioReplayMeta or MujocoSimulationMeta"
                )
            if isinstance(sim, MujocoSimulationMeta) and len(sim.kp) != len(self.actuated_joints):
                raise _bad("simulation.kp", sim.kp, f"expected {len(self.actuated_joints)} gains")
            if isinstance(sim, MujocoSimulationMeta) and len(sim.kd) != len(self.actuated_joints):
                raise _bad("simulation.kd", sim.kd, f"expected {len(self.actuated_joints)} gains")

    def _check_bookkeeping(self) -> None:
        nulls = self.null_keys
        if not isinstance(nulls, AbstractSet) or not all(isinstance(k, str) for k in nulls):
            raise InvalidInput("null_keys", f"{nulls!r}; expected a set of optional key names")
        unknown = sorted(nulls - set(OPTIONAL_META_KEYS))
        if unknown:
            raise InvalidInput(
                "null_keys", f"{', '.join(unknown)}; valid: {', '.join(OPTIONAL_META_KEYS)}"
            )
        # a key given a value (e.g. by dataclasses.replace) is no longer null
        kept = frozenset(key for key in nulls if getattr(self, key) is None)
        object.__setattr__(self, "null_keys", kept)
        if not isinstance(self.extra, Mapping):
            raise InvalidInput("extra", f"{type(self.extra).__name__}; expected a dict")
        extra: dict[str, Any] = {}
        for key, value in self.extra.items():
            if not isinstance(key, str) or key in _KNOWN_KEYS:
                raise InvalidInput(
                    "extra", f"key {key!r}: extra keys are strings other than the known keys"
                )
            extra[key] = _json_value(key, value)
        object.__setattr__(self, "extra", extra)

    # -------------------------------------------------------------------------- JSON
    def to_json(self) -> dict[str, Any]:
        """The file's meta object: required keys, the set optional ones, then :attr:`extra`.

        Returns:
            A new dict of JSON values (lists, not tuples); ``json.dumps`` writes it.
        """
        out: dict[str, Any] = {}
        for key in REQUIRED_META_KEYS + OPTIONAL_META_KEYS:
            value = getattr(self, key)
            if value is None:
                if key in REQUIRED_META_KEYS or key in self.null_keys:
                    out[key] = None
                continue
            if key == "infeasible":
                out[key] = [entry.to_json() for entry in value]
            elif key == "simulation":
                out[key] = value.to_json()
            else:
                out[key] = list(value) if isinstance(value, tuple) else value
        out.update({key: _json_value(key, val) for key, val in self.extra.items()})
        return out

    @classmethod
    def from_json(cls, data: Mapping[str, Any]) -> TrajectoryMeta:
        """Read and check a file's meta object.

        Args:
            data: The decoded JSON object.

        Returns:
            The typed metadata; unknown keys go to :attr:`extra`, null optional keys to
            :attr:`null_keys`.

        Raises:
            InvalidInput: Not an object, a missing required key, a wrong type or value (the
                message names the key and what is valid).
        """
        if not isinstance(data, Mapping):
            raise InvalidInput("meta", f"got {type(data).__name__}; expected a JSON object")
        missing = [key for key in REQUIRED_META_KEYS if key not in data]
        if missing:
            raise InvalidInput(
                "meta", f"missing required keys {', '.join(missing)} (docs/trajectory-file.md)"
            )
        known: dict[str, Any] = {}
        nulls: set[str] = set()
        extra: dict[str, Any] = {}
        for key, value in data.items():
            if not isinstance(key, str):
                raise InvalidInput("meta", f"key {key!r} is not a string; keys are strings")
            if key not in _KNOWN_KEYS:
                extra[key] = value
            elif value is None and key in OPTIONAL_META_KEYS:
                nulls.add(key)
            elif key == "infeasible":
                if isinstance(value, str | Mapping) or not isinstance(value, Sequence):
                    raise _bad(key, value, "expected a list of objects")
                known[key] = tuple(
                    SampleViolation.from_json(entry, f"infeasible[{i}]")
                    for i, entry in enumerate(value)
                )
            elif key == "simulation":
                known[key] = _simulation(value)
            else:
                known[key] = value
        return cls(**known, null_keys=frozenset(nulls), extra=extra)

    def to_json_str(self) -> str:
        """The meta as the file stores it: JSON with sorted keys (deterministic bytes)."""
        return json.dumps(self.to_json(), sort_keys=True, allow_nan=True)

    @classmethod
    def from_json_str(cls, text: str) -> TrajectoryMeta:
        """Read the meta from its JSON text.

        Raises:
            InvalidInput: Not JSON, nested too deeply, not an object, or any error of
                :meth:`from_json`.
        """
        try:
            data = json.loads(text)
        except ValueError as exc:  # JSONDecodeError, or an integer of more than 4300 digits
            raise InvalidInput("meta", f"not JSON ({str(exc)[:120]})") from None
        except RecursionError:
            raise InvalidInput("meta", "JSON nested too deeply to read") from None
        return cls.from_json(data)

    # -------------------------------------------------------------------------- old access
    def __getitem__(self, key: str) -> Any:
        """Deprecated: ``meta[key]``, the file's JSON value of ``key``; use the attribute.

        Kept for scripts written for the dict meta of version 0.1.

        Raises:
            UnknownMetaKey: A key the file does not hold.
        """
        warnings.warn(
            f"TrajectoryMeta[{key!r}] is deprecated; use the attribute", DeprecationWarning, 2
        )
        data = self.to_json()
        if key not in data:
            raise UnknownMetaKey(key, sorted(data))
        return data[key]

    def get(self, key: str, default: Any = None) -> Any:
        """Deprecated: ``meta.get(key, default)`` of the dict meta; use the attribute."""
        warnings.warn(
            f"TrajectoryMeta.get({key!r}) is deprecated; use the attribute", DeprecationWarning, 2
        )
        return self.to_json().get(key, default)

    def check_arrays(self, *, n_legs: int, n_actuated: int) -> None:
        """Check the lengths against a trajectory's arrays.

        Args:
            n_legs: Columns L of ``contact`` (rows of each ``wrench`` sample).
            n_actuated: Columns k of ``u``.

        Raises:
            InvalidInput: ``legs`` not of length L, ``actuated_joints`` not of length k.
        """
        if len(self.legs) != n_legs:
            raise _bad(
                "legs", list(self.legs), f"expected {n_legs} names: contact has {n_legs} columns"
            )
        if len(self.actuated_joints) != n_actuated:
            raise _bad(
                "actuated_joints",
                list(self.actuated_joints),
                f"expected {n_actuated} names: u has {n_actuated} columns",
            )
