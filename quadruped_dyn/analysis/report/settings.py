r"""What the report computes: :class:`ReportSettings`, its presets and the grid scaling.

The paper's **experimental inputs** (:math:`\xi_{1limit} = 10°`, sec. 4.3; trot
:math:`T_{max} = 0.8` s at S = 0, sec. 4.2) are fields of :class:`ReportSettings`; for a robot other
than Collie-2 they are assumptions, labelled so in report.md.

The grids of the presets (:meth:`ReportSettings.quick`, :meth:`ReportSettings.default`) scale with
the leg length :math:`l` (:func:`planners.wholebody.leg_length`) relative to Collie-2's
:math:`l_{ref} = 0.3` m (:data:`L_REF`, sec. 5), as walks of the same Froude number and
dimensionless period: periods :math:`\times\sqrt{l/l_{ref}}`, speeds :math:`\times\sqrt{l/l_{ref}}`
(speed :math:`\propto\sqrt{gl}`), strides (bisection top and tolerance) and swing height
:math:`\times l/l_{ref}`, each rounded to 4 significant digits; Collie-2's grid is the paper size,
unchanged (:func:`scaled_settings`).

The gaits the report knows are named once, here (:data:`GAITS`, :data:`TROT`, :data:`PACE`,
:data:`CRAWL`); every other module of the report refers to these constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, Any

from planners.pendulum import PACE_XI1_LIMIT_PAPER, TROT_T_MAX_S0_PAPER
from quadruped_dyn.exceptions import InvalidInput, UnknownGait
from quadruped_dyn.validation import check_walk_size

if TYPE_CHECKING:
    from quadruped_dyn.robot import Robot

__all__ = [
    "COLLIE2",
    "CRAWL",
    "GAITS",
    "L_REF",
    "PACE",
    "TROT",
    "ReportSettings",
    "grid_scale",
    "scaled_settings",
]

TROT = "trot"
"""The diagonal gait of sec. 4.2 (duty factor 0.5): the paper's choice for energy."""
PACE = "pace"
"""The lateral gait of sec. 4.3 (duty factor 0.5): the paper's choice for maximum speed."""
CRAWL = "crawl"
"""The static crawl (duty factor 0.75), the reference of sec. 8.3.1."""
GAITS = (TROT, PACE, CRAWL)
"""The gaits the report sweeps by default, in report order: the paper's three (sec. 7). Any gait
of the registry (:data:`planners.gaits.GAITS`) can be added with ``ReportSettings(gaits=...)``."""

L_REF = 0.3
"""Collie-2's leg length, the reference of the grid scaling [m] (sec. 5: l = 0.3 m)."""

COLLIE2 = "collie2"
"""Registry name of the paper's robot (the inputs and stated results are its own)."""


@dataclass(frozen=True)
class ReportSettings:
    r"""What the report computes; :meth:`quick` and :meth:`default` are the presets.

    Attributes:
        robot: Registered robot name.
        periods: Periods of the sweeps [s].
        speeds: Speeds of the energy grid [m/s]; the stride is :math:`S = V_G\alpha T`.
        gaits: Gaits of the registry (:data:`planners.gaits.GAITS`), in report order; default
            the paper's ``trot``, ``pace``, ``crawl``.
        samples_per_cycle: Samples per cycle of every walk.
        cycles: Cycles of every walk (steady from t = 0; energies are per cycle).
        mu: Friction coefficient.
        swing_height: Foot lift height [m].
        stride_search_max: Top of the max-stride bisection [m].
        stride_tol: Bracket width of the bisection [m].
        xi_limit_deg: Pace limit angle [deg] (**input**, the paper's experiment: 10).
        trot_T_max_at_S0: Trot maximum period at S = 0 [s] (**input**, the paper's experiment:
            0.8).
        preset: Name of the preset.
    """

    robot: str = COLLIE2
    periods: tuple[float, ...] = (0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    speeds: tuple[float, ...] = (0.04, 0.08, 0.12, 0.16, 0.2, 0.24)
    gaits: tuple[str, ...] = GAITS
    samples_per_cycle: int = 100
    cycles: int = 1
    mu: float = 0.6
    swing_height: float = 0.03
    stride_search_max: float = 0.6
    stride_tol: float = 0.004
    xi_limit_deg: float = math.degrees(PACE_XI1_LIMIT_PAPER)
    trot_T_max_at_S0: float = TROT_T_MAX_S0_PAPER
    preset: str = "default"

    def __post_init__(self) -> None:
        from planners.gaits import GAITS as REGISTERED

        if not self.gaits or len(set(self.gaits)) != len(self.gaits):
            raise InvalidInput("gaits", f"{self.gaits!r}; need distinct registered gaits")
        for g in self.gaits:
            if g not in REGISTERED:
                raise UnknownGait(g, tuple(REGISTERED))
        for name in ("periods", "speeds"):
            vals = getattr(self, name)
            if len(vals) == 0 or not all(math.isfinite(x) and x > 0 for x in vals):
                raise InvalidInput(name, f"{vals!r}; need at least one finite value > 0")
        for name in ("mu", "stride_search_max", "stride_tol", "xi_limit_deg", "trot_T_max_at_S0"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x > 0):
                raise InvalidInput(name, f"{x!r}; must be finite and > 0")
        check_walk_size(self.samples_per_cycle, self.cycles)  # the work limits, docs/limits.md

    @classmethod
    def default(cls, **overrides: Any) -> ReportSettings:
        """The full report: 7 periods × 6 speeds × 3 gaits, 100 samples per cycle.

        The grid is Collie-2's scaled to the robot (:func:`scaled_settings` with
        :func:`grid_scale`); values given in ``overrides`` are used as they are.

        Args:
            **overrides: Fields to set (e.g. ``robot="go2"``).

        Raises:
            UnknownRobot: If the robot is not registered.
        """
        return _preset(cls(), overrides)

    @classmethod
    def quick(cls, **overrides: Any) -> ReportSettings:
        """A coarse report for tests: 4 periods × 3 speeds, 40 samples per cycle, one cycle.

        The grid is Collie-2's scaled to the robot (:func:`scaled_settings` with
        :func:`grid_scale`); values given in ``overrides`` are used as they are.

        Args:
            **overrides: Fields to set (e.g. ``robot="go2"``).

        Raises:
            UnknownRobot: If the robot is not registered.
        """
        base = cls(
            periods=(0.5, 0.6, 0.7, 0.8),
            speeds=(0.06, 0.12, 0.18),
            samples_per_cycle=40,
            cycles=1,
            stride_tol=0.02,
            preset="quick",
        )
        return _preset(base, overrides)

    def to_json(self) -> dict[str, Any]:
        """The ``settings`` object of report.json (docs/report-json.md); tuples become lists."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in fields(self)
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> ReportSettings:
        """The settings of a report.json ``settings`` object (inverse of :meth:`to_json`).

        Args:
            data: The ``settings`` object.

        Raises:
            InvalidInput: On a missing or bad field.
            UnknownGait: On a gait the report does not know.
        """
        names = [f.name for f in fields(cls)]
        if not isinstance(data, dict) or set(data) != set(names):
            given = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise InvalidInput("settings", f"{given}; need the fields {', '.join(names)}")
        tuples = {k: tuple(data[k]) for k in ("periods", "speeds", "gaits")}
        return cls(**{**data, **tuples})


def grid_scale(robot: str | Robot) -> float:
    r"""Length ratio :math:`l/l_{ref}` of a robot to Collie-2 (:data:`L_REF` = 0.3 m).

    Args:
        robot: A registered robot name or a :class:`~quadruped_dyn.robot.Robot`; ``l`` is
            :func:`planners.wholebody.leg_length` of its first (fore-right) leg.

    Raises:
        UnknownRobot: If a name is not registered.
    """
    from planners.wholebody import leg_length
    from quadruped_dyn.analysis.sweep import cached_robot

    model = cached_robot(robot) if isinstance(robot, str) else robot
    return float(leg_length(model, model.legs[0])) / L_REF


def _sig4(x: float) -> float:
    """``x`` rounded to 4 significant digits."""
    return float(f"{x:.4g}")


def scaled_settings(settings: ReportSettings, scale: float) -> ReportSettings:
    r"""The settings with their grid scaled to a robot of length ratio ``scale`` (module doc).

    Periods and speeds are multiplied by :math:`\sqrt{scale}`, ``stride_search_max``,
    ``stride_tol`` and ``swing_height`` by ``scale``; each is rounded to 4 significant digits.
    A ratio within 1e-9 of 1 (Collie-2, whose computed l is 0.3 m to the last bits) returns the
    settings unchanged.

    Args:
        settings: The settings to scale.
        scale: Length ratio :math:`l/l_{ref}` [-], finite and > 0 (:func:`grid_scale`).

    Raises:
        InvalidInput: If scale is not finite and positive.
    """
    if not (isinstance(scale, int | float) and math.isfinite(scale) and scale > 0):
        raise InvalidInput("scale", f"{scale!r}; must be finite and > 0")
    if abs(scale - 1.0) <= 1e-9:
        return settings
    root = math.sqrt(scale)
    return replace(
        settings,
        periods=tuple(_sig4(T * root) for T in settings.periods),
        speeds=tuple(_sig4(V * root) for V in settings.speeds),
        stride_search_max=_sig4(settings.stride_search_max * scale),
        stride_tol=_sig4(settings.stride_tol * scale),
        swing_height=_sig4(settings.swing_height * scale),
    )


def _preset(base: ReportSettings, overrides: dict[str, Any]) -> ReportSettings:
    """A preset scaled to ``overrides["robot"]`` (default the base's), then the overrides set."""
    robot = overrides.get("robot", base.robot)
    scaled = scaled_settings(replace(base, robot=robot), grid_scale(robot))
    return replace(scaled, **overrides)
