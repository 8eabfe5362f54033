r"""The report's assumptions ledger: every value it uses that is not in the paper, with its source.

The paper gives Collie-2's leg length, swing-leg inertia and hip pitch torque limit (sec. 5), two
experimental stability limits (sec. 4) and the form of its motors (assumption 2, eq. 21); it gives
no mass, no mass distribution, no motor constants, no sole size. :func:`assumptions` lists what
the report uses in their place (:class:`~.model.Assumption`):

* **Collie-2**: every numeric value of ``urdf/collie2_params.toml`` whose source comment is not a
  section of the paper (``assumed: ...``, ``calibrated: ...``, or a value chosen within the
  paper's assumption 2), read with its comment from that file (:func:`collie2_param_entries`),
  and the total mass the model gets from them (Pinocchio);
* **another robot**: the registry's overrides and defaults (:mod:`quadruped_dyn.registry`:
  torque limits, motors R, G, K, point feet) and the paper's Collie-2 inputs, assumed for it;
* **every robot**: the report's settings (:mod:`.settings`: friction, grids, samples, swing
  height, bisection) and the walks' posture (the planner's defaults,
  :class:`planners.wholebody.WalkSpec`).

Each entry says which of the five conclusions (:data:`~.conclusions.CONCLUSIONS`) it can
influence. That mapping is **qualitative**, a first reading of where the value enters the
computation (:data:`INFLUENCE_NOTE`). The quantitative influence of the mass, torque limit,
stability input, friction and sole groups is measured by :mod:`.sensitivity`, whose verdicts
replace those groups' texts in the report (:func:`.sensitivity.quantified_influence`).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadruped_dyn.analysis.report.model import Assumption
from quadruped_dyn.analysis.report.settings import COLLIE2, ReportSettings
from quadruped_dyn.exceptions import InvalidURDF

if TYPE_CHECKING:
    from quadruped_dyn.robot import Robot

__all__ = [
    "INFLUENCES",
    "INFLUENCE_NOTE",
    "TERM_GROUPS",
    "TOTAL_MASS",
    "assumptions",
    "collie2_param_entries",
    "influence_texts",
]

INFLUENCE_NOTE = (
    "the conclusions each assumption can influence are a first qualitative mapping (where the "
    "value enters the computation); its quantitative influence is the sensitivity analysis, not "
    "yet computed"
)
"""How to read the ``conclusions`` and ``influence`` of every entry (report.json's
``assumptions_note``)."""

TOTAL_MASS = "robot.total_mass"
"""Name of the ledger's total-mass entry (computed by Pinocchio from the assumed parts)."""

#: Unit of a parameter file key [SI]; keys absent here have none ("-").
_UNITS = {
    "mass": "kg",
    "size": "m",
    "xyz": "m",
    "radius": "m",
    "length": "m",
    "width": "m",
    "inward": "m",
    "hx": "m",
    "hy": "m",
    "thickness": "m",
    "thigh_length": "m",
    "shank_length": "m",
    "hip_x": "m",
    "hip_y": "m",
    "hip_z": "m",
    "lower": "rad",
    "upper": "rad",
    "effort": "N m",
    "resistance": "ohm",
    "torque_constant": "N m/A",
    "gear_ratio": "-",
    "no_load_speed_rpm": "rpm",
}
_SKIPPED_TABLES = ("robot", "materials")  # a name and display colours
_LINE = re.compile(r"^\s*(\w+)\s*=\s*(.+?)\s*#\s*(.*?)\s*$")
_TABLE = re.compile(r"^\s*(\[\[?)\s*([\w.]+)\s*\]\]?\s*$")

INFLUENCES: dict[str, tuple[tuple[int, ...], str]] = {
    "mass": (
        (1, 2, 4, 5),
        "qualitative: the weight and its distribution set the pendulums of sec. 4 (a, b), the "
        "stance torques that bind at the max-speed strides, and C_sp, C_body of eq. 23",
    ),
    "shape": (
        (1, 2, 4, 5),
        "qualitative: a part's size or position, hence its inertia and CoM in the dynamics",
    ),
    "geometry": (
        (1, 2, 3, 4, 5),
        "qualitative: lever arms of the stance legs and the pendulums' geometry (sec. 4)",
    ),
    "sole": (
        (1, 2, 3, 5),
        "qualitative: the trot pendulum's tolerance (sec. 4.2), the pace pivot, and the "
        "centre-of-pressure bounds of the QP at the max-speed strides",
    ),
    "point_feet": (
        (1, 2, 3, 5),
        "qualitative: no sole, so no trot diagonal pendulum (trot is capped by the pace T_max) "
        "and no centre-of-pressure bounds",
    ),
    "torque_limit": (
        (2, 3, 5),
        "qualitative: a torque limit of the QP; it decides V_Gmax where it binds (the "
        "max-speed strides) and so the trot-pace speed comparison",
    ),
    "joint_range": (
        (2, 3, 5),
        "qualitative: a joint range; it bounds the reachable strides",
    ),
    "motor": (
        (4, 5),
        "qualitative: weight R/(G K)^2 of the joint's torque in the Joule loss (eq. 21): it "
        "shifts P, the fitted coefficients and T_opt, and the trot-pace energy ranking",
    ),
    "velocity_limit": (
        (),
        "none: only the URDF velocity limit, which no computation of the report uses",
    ),
    "stability_input": (
        (1, 2, 3, 5),
        "qualitative: the stability limits of sec. 4, which cap the stable strides and periods",
    ),
    "friction": (
        (2, 3, 5),
        "qualitative: the friction cone of the QP, a feasibility bound at wide strides",
    ),
    "swing_height": (
        (2, 4),
        "qualitative: the lifting term C_up of eq. 23 and the swing torques",
    ),
    "period_grid": (
        (2, 3, 4),
        "qualitative: where V_Gmax and the minimum of P in T are looked for, and the points "
        "of the fit of eq. 23",
    ),
    "speed_grid": (
        (4, 5),
        "qualitative: the points of the fit of eq. 23 and the speeds of the gait selection",
    ),
    "sampling": (
        (2, 3, 4, 5),
        "qualitative: the QP samples where the limits are checked and the quadrature of eq. 21",
    ),
    "bisection_top": (
        (2, 3),
        "qualitative: the largest stride the bisection can find",
    ),
    "bisection_tol": (
        (2, 3, 5),
        "qualitative: the resolution tol/(alpha T) that conclusions (2) and (5) are judged against",
    ),
    "hip_height": (
        (2, 4, 5),
        "qualitative: the stance legs' lever arms and knee torques, hence the torques at the "
        "max-speed strides and C_sp, C_body of eq. 23",
    ),
    "support_motion": (
        (4, 5),
        "qualitative: the support torques, hence C_sp and P",
    ),
    "roll_motion": (
        (4, 5),
        "qualitative: the roll torques, hence C_body and P of pace",
    ),
}
"""Influence group -> (the conclusions it can influence, how, in words): a first qualitative
mapping (:data:`INFLUENCE_NOTE`). Every entry of the ledger names its group."""


TERM_GROUPS: dict[str, tuple[str, ...]] = {
    "C_sw": ("mass", "shape", "motor", "sampling"),
    "C_up": ("swing_height", "mass", "shape", "motor", "sampling"),
    "C_sp": ("mass", "geometry", "hip_height", "support_motion", "motor", "sampling"),
}
"""Term of dP/dT (eq. 23) -> the influence groups of the ledger that enter it: a qualitative
mapping (the swing legs' inertia and the lift height for the swing terms; the weight, the stance
legs' lever arms and the support motion for the support term; the motors' Joule weights and the
sampling for all), used by report.md to name the assumptions behind the decisive term of
``t_opt_explanation``."""


def _entry(
    name: str, value: float | tuple[float, ...] | str, unit: str, source: str, kind: str, group: str
) -> Assumption:
    """A ledger entry whose conclusions are its influence group's."""
    return Assumption(name, value, unit, source, kind, INFLUENCES[group][0], group)


def influence_texts(entries: tuple[Assumption, ...]) -> dict[str, str]:
    """Influence group -> how, for the groups the entries name, in :data:`INFLUENCES` order.

    Args:
        entries: The ledger (:func:`assumptions`).

    Returns:
        report.json's ``assumptions_influence``.
    """
    used = {a.influence for a in entries}
    return {g: how for g, (_, how) in INFLUENCES.items() if g in used}


def collie2_param_entries(path: str | Path | None = None) -> list[tuple[str, Any, str]]:
    """Every numeric value of Collie-2's parameter file with its source comment.

    Args:
        path: The parameter file (default ``urdf/collie2_params.toml``,
            :func:`quadruped_dyn.data.collie2_params_path`).

    Returns:
        ``(name, value, comment)`` in file order: ``name`` is the dotted key, with an array of
        tables indexed by its part's ``name`` (``"links.thigh.parts[knee_motor].mass"``);
        ``value`` a number or a list of numbers as ``tomllib`` reads it; ``comment`` the text
        after ``#``. The ``[robot]`` and ``[materials]`` tables are skipped (a name, colours).

    Raises:
        InvalidURDF: If the file is not valid TOML, or a numeric value has no comment.
    """
    from quadruped_dyn.data import collie2_params_path

    path = Path(path) if path is not None else collie2_params_path()
    text = path.read_text(encoding="utf-8")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidURDF(str(path), f"not valid TOML: {exc}") from exc
    out: list[tuple[str, Any, str]] = []
    table: Any = data
    prefix, counts = "", dict[str, int]()
    for number, line in enumerate(text.splitlines(), 1):
        if m := _TABLE.match(line):
            dotted = m.group(2)
            node: Any = data
            for key in dotted.split("."):
                node = node[key]
            if m.group(1) == "[[":
                i = counts[dotted] = counts.get(dotted, -1) + 1
                table = node[i]
                prefix = f"{dotted}[{table.get('name', i)}]"
            else:
                table, prefix = node, dotted
            continue
        m = _LINE.match(line)
        if m is None or prefix.split(".")[0] in _SKIPPED_TABLES:
            continue
        key, comment = m.group(1), m.group(3)
        value = table[key]
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        if numeric or (isinstance(value, list) and all(isinstance(x, int | float) for x in value)):
            if not comment:
                raise InvalidURDF(str(path), f"line {number}: {key} has no source comment")
            out.append((f"{prefix}.{key}", value, comment))
    return out


def _source(comment: str) -> tuple[str, str] | None:
    """``(kind, source)`` of a parameter comment, or None for a value of the paper."""
    if comment.startswith("assumed"):
        return "assumed", comment
    if comment.startswith("calibrated"):
        return "calibrated", comment
    if comment.startswith("assumption"):
        return "assumed", f"assumed within the paper's {comment}"
    return None  # "sec. 5: ..." and the like: the paper's value


def _param_group(name: str) -> str:
    """The influence group of a parameter of Collie-2's file (:data:`INFLUENCES`)."""
    key = name.rsplit(".", 1)[1]
    if name.startswith("joints.") and key == "effort":
        return "torque_limit"
    if name.startswith("joints."):
        return "joint_range"
    if name.startswith("motors."):
        return "velocity_limit" if key == "no_load_speed_rpm" else "motor"
    if name.startswith("sole."):
        return "sole"
    if name.startswith("geometry."):
        return "geometry"
    return "mass" if key == "mass" else "shape"


def _collie2(robot: Robot) -> list[Assumption]:
    """The ledger entries of Collie-2's model: its parameter file and the total mass."""
    import pinocchio as pin

    out = [
        _entry(
            TOTAL_MASS,
            float(pin.computeTotalMass(robot.model)),
            "kg",
            "assumed: the sum of the assumed part masses of urdf/collie2_params.toml (below); "
            "the paper gives none",
            "assumed",
            "mass",
        )
    ]
    for name, value, comment in collie2_param_entries():
        src = _source(comment)
        if src is None:
            continue
        number = tuple(float(x) for x in value) if isinstance(value, list) else float(value)
        unit = _UNITS.get(name.rsplit(".", 1)[1], "-")
        out.append(_entry(name, number, unit, src[1], src[0], _param_group(name)))
    return out


_MOTOR_ATTRS = (("resistance", "ohm"), ("gear_ratio", "-"), ("torque_constant", "N m/A"))


def _registry(robot: Robot, settings: ReportSettings) -> list[Assumption]:
    """The ledger entries of another robot: the registry's overrides, defaults and inputs."""
    from quadruped_dyn.registry import get_robot_spec

    spec = get_robot_spec(robot.name)
    registry = f"assumed (quadruped_dyn/registry.py): {spec.notes}"
    out = []
    for joint in spec.assumed_torque_limits:
        limit = float(robot.torque_limits[robot.actuated_joints.index(joint)])
        out.append(
            _entry(f"torque_limits.{joint}", limit, "N m", registry, "assumed", "torque_limit")
        )
    default = (
        "assumed: the documented default motor (quadruped_dyn.robot.DEFAULT_MOTOR), the URDF "
        "has none; P is then relative, not in joules"
    )
    for joint, motor in zip(robot.actuated_joints, robot.motors, strict=True):
        if not motor.assumed:
            continue
        given = joint in spec.motors
        for attr, unit in _MOTOR_ATTRS:
            out.append(
                _entry(
                    f"motors.{joint}.{attr}",
                    float(getattr(motor, attr)),
                    unit,
                    registry if given else default,
                    "assumed" if given else "default",
                    "motor",
                )
            )
    if robot.sole is None:
        out.append(_entry("feet", "point", "-", registry, "assumed", "point_feet"))
    for name, unit in (("xi_limit_deg", "deg"), ("trot_T_max_at_S0", "s")):
        out.append(
            _entry(
                f"settings.{name}",
                float(getattr(settings, name)),
                unit,
                "assumed: the paper's Collie-2 experimental value (sec. 4), for this robot "
                "(quadruped_dyn/analysis/report/settings.py)",
                "input",
                "stability_input",
            )
        )
    return out


#: Report settings in the ledger: unit, why this value, influence group.
_SETTINGS: dict[str, tuple[str, str, str]] = {
    "mu": ("-", "a rubber sole on a floor; the paper gives no friction coefficient", "friction"),
    "swing_height": ("m", "the foot lift; the paper gives none", "swing_height"),
    "periods": ("s", "the period grid of the sweeps", "period_grid"),
    "speeds": ("m/s", "the speed grid of the energy sweep", "speed_grid"),
    "samples_per_cycle": ("-", "time discretisation of every walk", "sampling"),
    "cycles": ("-", "cycles of every walk (steady from t = 0)", "sampling"),
    "stride_search_max": ("m", "top of the maximum-stride bisection", "bisection_top"),
    "stride_tol": ("m", "bracket width of the maximum-stride bisection", "bisection_tol"),
}


def _settings(settings: ReportSettings) -> list[Assumption]:
    """The ledger entries of the report's settings (:mod:`.settings`)."""
    out = []
    for name, (unit, why, group) in _SETTINGS.items():
        value = getattr(settings, name)
        out.append(
            _entry(
                f"settings.{name}",
                tuple(float(x) for x in value) if isinstance(value, tuple) else value,
                unit,
                f"assumed: {why} (preset {settings.preset!r}, "
                "quadruped_dyn/analysis/report/settings.py)",
                "setting",
                group,
            )
        )
    return out


def _posture(robot: Robot) -> list[Assumption]:
    """The walks' posture: the planner's default hip height, support and roll motions."""
    import pinocchio as pin

    from planners.wholebody import WalkSpec, standing_configuration

    q = standing_configuration(robot)
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    hip_pitch = [robot.model.getJointId(joints[1]) for joints in robot.leg_joints.values()]
    height = float(sum(data.oMi[j].translation[2] for j in hip_pitch) / len(hip_pitch))
    defaults = {f.name: f.default for f in fields(WalkSpec)}
    why = "assumed: the planner's default (planners.wholebody.WalkSpec), the paper gives none"
    return [
        _entry(
            "posture.hip_height",
            height,
            "m",
            f"{why}: hip pitch axes at 0.85 l, knees bent",
            "assumed",
            "hip_height",
        ),
        _entry(
            "posture.support",
            str(defaults["support"]),
            "-",
            f"{why}: constant body height in support, not sec. 6.2.2's Galerkin optimum",
            "assumed",
            "support_motion",
        ),
        _entry(
            "posture.roll",
            str(defaults["roll"]),
            "-",
            f"{why}: the body's roll follows the pace pendulum (sec. 3.2)",
            "assumed",
            "roll_motion",
        ),
    ]


def assumptions(robot: Robot, settings: ReportSettings) -> tuple[Assumption, ...]:
    """The assumptions ledger of a report (module docstring), in a fixed order.

    Args:
        robot: The reported robot (its values are read from it and from Pinocchio).
        settings: The report's settings.

    Returns:
        The robot's entries (Collie-2: its parameter file's; another robot: the registry's),
        then the settings', then the posture's; each entry's ``influence`` is a group of
        :data:`INFLUENCES` (:func:`influence_texts`).
    """
    own = _collie2(robot) if robot.name == COLLIE2 else _registry(robot, settings)
    out = [*own, *_settings(settings), *_posture(robot)]
    bad = [a.name for a in out if isinstance(a.value, float) and not math.isfinite(a.value)]
    if bad:
        raise InvalidURDF(robot.name, f"non-finite assumed values: {', '.join(bad)}")
    return tuple(out)
