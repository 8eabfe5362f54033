r"""The reproduction report: sec. 4-8 of the paper from the engine's own computations.

:func:`build_report` computes

* **stability** (sec. 4): pace :math:`T_{max}` by eq. (10) and by the exact pendulum solution from
  the input :math:`\xi_{1limit}`; trot :math:`T_{max}(S)` of the diagonal pendulum calibrated on
  the input :math:`T_{max}(S = 0)` and predicted elsewhere
  (:mod:`quadruped_dyn.analysis.criteria.stability`);
* **maximum speed** (sec. 5): eq. (14)-(19) from the robot's J, l, U_limit, and from the full
  dynamics the largest feasible and stable stride of every gait and period, by bisection
  (:mod:`quadruped_dyn.analysis.criteria.max_speed`);
* **energy** (sec. 6-7): for every gait, period and speed the Joule loss (eq. 21) of the
  Joule-optimal QP torques, the positive work (eq. 20) and :math:`P` (eq. 22), the fit of eq. (23)
  with its goodness and constancy check, and :math:`T_{opt}` per speed
  (:mod:`quadruped_dyn.analysis.criteria.energy_fit`);
* the **gait selection** (sec. 8.3.3) and the five **conclusions** of the abstract, each with
  whether it holds for this model and the computed evidence;

and writes ``DIR/report.md``, PNG figures and ``DIR/report.json`` (DESIGN.md sec. 6). The
whole-body points run as a resumable sweep cached in ``DIR/sweep``
(:mod:`quadruped_dyn.analysis.sweep`).

The paper's **experimental inputs** (:math:`\xi_{1limit} = 10°`, trot :math:`T_{max} = 0.8` s at
S = 0) are parameters of :class:`ReportSettings`, marked as inputs in the report. The paper's
stated results, used only for the side-by-side comparison table, are in :data:`PAPER_VALUES`.

**Any registered robot** (``ReportSettings(robot=...)``, :func:`quadruped_dyn.registry.robot_names`)
is reported with the same recipe; the robot-specific parts are:

* the inputs are Collie-2's experimental values: for another robot they are **assumptions**,
  labelled so in report.md ("the paper's Collie-2 value, assumed for this robot");
* the trot diagonal pendulum needs soles (its tolerance is the sole's width, calibrated on the
  measured :math:`T_{max}(S = 0)`): for point feet its :math:`T_{max}` is not defined by the model
  (``null`` in report.json with a ``reason``), and trot's stability cap is the pace
  :math:`T_{max}` of eq. (10)
  (:data:`quadruped_dyn.analysis.criteria.stability.TROT_CAP_RULE_POINT_FEET`),
  which is also the :math:`T_{max}` of eq. (14);
* where :math:`\xi_{1limit} \ge b/a` (eq. 9 violated), the exact pace :math:`T_{max}` is ``null``
  with a reason (eq. 10, the limit used, exists);
* the paper's numbers are Collie-2's: the paper-versus-engine table is given for Collie-2 only;
* the grids of the presets (:meth:`ReportSettings.quick`, :meth:`ReportSettings.default`) scale
  with the leg length :math:`l` (:func:`planners.wholebody.leg_length`) relative to Collie-2's
  :math:`l_{ref} = 0.3` m (:data:`L_REF`), as walks of the same Froude number and dimensionless
  period: periods :math:`\times\sqrt{l/l_{ref}}`, speeds :math:`\times\sqrt{l/l_{ref}}` (speed
  :math:`\propto\sqrt{gl}`), strides (bisection top and tolerance) and swing height
  :math:`\times l/l_{ref}`, each rounded to 4 significant digits; Collie-2's grid is the paper
  size, unchanged (:func:`scaled_settings`).

**Comparison across robots.** ``build_report(..., compare=...)`` adds the table of
:func:`quadruped_dyn.analysis.criteria.compare.compare_robots` (pendulum :math:`T_{max}`, analytic
:math:`V_{Gmax}`, :math:`T_{opt}` and :math:`P` at a common Froude number) for Collie-2 and the
reported robot, or for any list of robots (``"all"``: every registered one). It is computed as a
resumable sweep in ``DIR/compare`` (one point per robot, the quick recipe with the quick preset)
and stored under ``"comparison"`` in report.json. Its recipe is the same for every robot and is
not the one of the sections above: it measures every robot at its standing posture (hip height
0.85 l, knees bent) while the sections above use the neutral posture (legs straight, as the
paper's App. B and sec. 5 values of Collie-2), so the two differ for the same robot.
"""

from __future__ import annotations

import json
import math
import re
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from planners.pendulum import PACE_XI1_LIMIT_PAPER, TROT_T_MAX_S0_PAPER
from quadruped_dyn.exceptions import InvalidInput, UnknownGait
from quadruped_dyn.fileio import atomic_write

__all__ = [
    "CONCLUSIONS",
    "L_REF",
    "PAPER_VALUES",
    "ReportSettings",
    "build_report",
    "compare_point",
    "grid_scale",
    "report_point",
    "scaled_settings",
]

GAITS = ("trot", "pace", "crawl")

PAPER_VALUES = {
    "pace_T_max": 0.85,  # sec. 4.3 [s]
    "trot_T_max_S6": 0.6,  # sec. 4.2, S = 6 cm [s]
    "S_max": 0.3,  # sec. 5 [m], at T_max = 0.8 s
    "type": "a",  # sec. 5
    "T_opt_trot": 0.8,  # sec. 8.2.3 [s]
    "U_limit": 1.15,  # sec. 5 [N m]
    "J": 0.0153,  # sec. 5 [kg m^2]
    "l": 0.3,  # sec. 5 [m]
    "pace_unstable_above": 0.9,  # sec. 8.2.1 [s]
}
"""Results the paper states (for comparison only; never used in a computation)."""

L_REF = 0.3
"""Collie-2's leg length, the reference of the grid scaling [m] (sec. 5: l = 0.3 m)."""

COLLIE2 = "collie2"
"""Registry name of the paper's robot (the inputs and stated results are its own)."""

CONCLUSIONS = (
    "The shorter a period is, the more stably the quadruped can walk.",
    "It is desirable to walk with a longer period and wider stride in order to increase the "
    "maximum speed.",
    "There is a period which maximizes the speed.",
    "There is a period which minimizes the energy consumption for a given speed.",
    "Trot gait is desirable when the priority is placed on energy consumption. Pace gait is "
    "recommended when the priority is placed on maximum speed.",
)
"""The five conclusions of the abstract."""


@dataclass(frozen=True)
class ReportSettings:
    r"""What the report computes; :meth:`quick` and :meth:`default` are the presets.

    Attributes:
        robot: Registered robot name.
        periods: Periods of the sweeps [s].
        speeds: Speeds of the energy grid [m/s]; the stride is :math:`S = V_G\alpha T`.
        gaits: Gaits (``trot``, ``pace``, ``crawl``).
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

    robot: str = "collie2"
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

    def __post_init__(self):
        for g in self.gaits:
            if g not in GAITS:
                raise UnknownGait(g, GAITS)
        for name in ("periods", "speeds"):
            vals = getattr(self, name)
            if len(vals) == 0 or not all(math.isfinite(x) and x > 0 for x in vals):
                raise InvalidInput(name, f"{vals!r}; need at least one finite value > 0")
        for name in ("mu", "stride_search_max", "stride_tol", "xi_limit_deg", "trot_T_max_at_S0"):
            x = getattr(self, name)
            if not (math.isfinite(x) and x > 0):
                raise InvalidInput(name, f"{x!r}; must be finite and > 0")
        if self.samples_per_cycle < 8 or self.cycles < 1:
            raise InvalidInput("samples_per_cycle, cycles", "need >= 8 samples and >= 1 cycle")

    @classmethod
    def default(cls, **overrides) -> ReportSettings:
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
    def quick(cls, **overrides) -> ReportSettings:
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


def grid_scale(robot) -> float:
    r"""Length ratio :math:`l/l_{ref}` of a robot to Collie-2 (:data:`L_REF` = 0.3 m).

    Args:
        robot: A registered robot name or a :class:`~quadruped_dyn.robot.Robot`; ``l`` is
            :func:`planners.wholebody.leg_length` of its first (fore-right) leg.

    Raises:
        UnknownRobot: If a name is not registered.
    """
    from planners.wholebody import leg_length
    from quadruped_dyn.analysis.sweep import cached_robot

    if isinstance(robot, str):
        robot = cached_robot(robot)
    return float(leg_length(robot, robot.legs[0])) / L_REF


def _sig4(x: float) -> float:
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


def _preset(base: ReportSettings, overrides: dict) -> ReportSettings:
    robot = overrides.get("robot", base.robot)
    scaled = scaled_settings(replace(base, robot=robot), grid_scale(robot))
    return replace(scaled, **overrides)


def report_point(params: dict) -> dict:
    """Sweep point function of the report: dispatches on ``params["task"]``.

    Args:
        params: A walk point (``quadruped_dyn.analysis.sweep.walk_params``, task ``"walk"``) or a
            max-stride point (``criteria.max_speed.max_stride_params``, task ``"max_stride"``).

    Raises:
        InvalidInput: On an unknown task.
    """
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_point
    from quadruped_dyn.analysis.sweep import walk_point

    task = params.get("task")
    if task == "walk":
        return walk_point(params)
    if task == "max_stride":
        return max_stride_point(params)
    if task == "compare":
        return compare_point(params)
    raise InvalidInput("task", f"{task!r}; valid: 'walk', 'max_stride', 'compare'")


def compare_point(params: dict) -> dict:
    """Sweep point function of the comparison: one robot's row of the comparison table.

    Args:
        params: ``{"task": "compare", "engine": fingerprint, "robot": name, "quick": bool}``.

    Returns:
        :func:`quadruped_dyn.analysis.criteria.compare.robot_criteria` of the robot.

    Raises:
        UnknownRobot: If the robot is not registered.
    """
    from quadruped_dyn.analysis.criteria.compare import robot_criteria
    from quadruped_dyn.analysis.sweep import cached_robot

    return robot_criteria(cached_robot(params["robot"]), quick=bool(params["quick"]))


def _compare_names(compare, robot: str) -> tuple[str, ...]:
    from quadruped_dyn.registry import robot_names

    if compare is None:
        names = (COLLIE2, robot)
    elif isinstance(compare, str):
        if compare == "all":
            names = robot_names()
        elif compare == "none":
            names = ()
        else:
            names = tuple(x.strip() for x in compare.split(",") if x.strip())
    else:
        names = tuple(compare)
    known = robot_names()
    for n in names:
        if n not in known:
            from quadruped_dyn.exceptions import UnknownRobot

            raise UnknownRobot(n, known)
    return tuple(dict.fromkeys(names))


# ---- helpers -------------------------------------------------------------------------------------


def _clean(obj):
    """JSON-safe copy: NaN and infinities become None, numpy scalars Python numbers."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def _rel(engine: float, paper: float) -> float:
    return (engine - paper) / paper if paper else math.nan


def _fmt(x, digits: int = 4) -> str:
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if isinstance(x, float) and not math.isfinite(x):
        return "—" if math.isnan(x) else ("∞" if x > 0 else "−∞")
    return f"{x:.{digits}g}"


def _speed_key(V: float) -> str:
    return f"{V:g}"


@dataclass
class _Grid:
    """Energy grid of one gait: arrays over (period, speed)."""

    periods: np.ndarray
    speeds: np.ndarray
    P: np.ndarray  # (nT, nV), NaN if infeasible
    E_e: np.ndarray
    E_m: np.ndarray
    stride: np.ndarray
    feasible: np.ndarray  # bool
    stable: np.ndarray  # bool
    failure: list = field(default_factory=list)


# ---- the report ----------------------------------------------------------------------------------


def build_report(
    out: str | Path,
    *,
    settings: ReportSettings | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    compare: str | Sequence[str] | None = None,
) -> dict:
    """Compute the report and write ``out/report.md``, ``out/report.json`` and the figures.

    Args:
        out: Output directory (created); the sweep cache is ``out/sweep`` (a rerun resumes it),
            the comparison's ``out/compare``.
        settings: What to compute (default :meth:`ReportSettings.default`).
        workers: Local worker processes for the sweep (default one per core).
        scheduler: Dask distributed scheduler address, or None for local processes.
        progress: Show progress bars.
        compare: Robots of the comparison table (module docstring): None for Collie-2 and the
            reported robot, ``"all"`` for every registered robot, ``"none"`` for no table, or
            registry names (a sequence or a comma-separated string). The quick recipe of
            :func:`~quadruped_dyn.analysis.criteria.compare.robot_criteria` is used with the quick
            preset.

    Returns:
        The content of ``report.json``.

    Raises:
        InvalidInput: On bad settings.
        UnknownRobot: If the robot, or a robot to compare, is not registered.
    """
    from planners.gaits import make_gait
    from quadruped_dyn.analysis.criteria.max_speed import (
        analytic_max_speed,
        max_stride_params,
        robot_speed_parameters,
    )
    from quadruped_dyn.analysis.criteria.stability import gait_stability
    from quadruped_dyn.analysis.sweep import cached_robot, run_sweep, walk_params

    settings = settings or ReportSettings.default()
    t_start = time.perf_counter()
    out = Path(out)
    robot = cached_robot(settings.robot)
    compare_names = _compare_names(compare, settings.robot)
    out.mkdir(parents=True, exist_ok=True)
    xi_limit = math.radians(settings.xi_limit_deg)
    stab = gait_stability(robot, xi_limit=xi_limit, trot_T_max_at_S0=settings.trot_T_max_at_S0)
    speed_par = robot_speed_parameters(robot)
    # eq. 14's T_max: trot's at S = 0 (Collie-2: the input; point feet: the pace cap)
    analytic = analytic_max_speed(robot, T_max=stab.trot_T_max_at_S0)
    alpha = {g: make_gait(g).duty_factor for g in settings.gaits}

    # ---- the sweep: max-stride bisections first (longest), then the energy grid
    def walk(g: str, T: float, S: float) -> dict:
        return walk_params(
            robot=settings.robot,
            gait=g,
            period=T,
            stride=S,
            samples_per_cycle=settings.samples_per_cycle,
            cycles=settings.cycles,
            mu=settings.mu,
            objective="joule",
            swing_height=settings.swing_height,
        )

    periods = tuple(sorted(float(T) for T in settings.periods))
    speeds = tuple(sorted(float(V) for V in settings.speeds))
    stride_points = {
        (g, T): max_stride_params(
            walk(g, T, 0.0),
            s_max=settings.stride_search_max,
            tol=settings.stride_tol,
            s_stable=stab.max_stable_stride(g, T),
        )
        for g in settings.gaits
        for T in periods
    }
    energy_points = {
        (g, T, V): walk(g, T, V * alpha[g] * T)
        for g in settings.gaits
        for T in periods
        for V in speeds
    }
    sweep = run_sweep(
        report_point,
        [*stride_points.values(), *energy_points.values()],
        directory=out / "sweep",
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="report sweep",
    )
    from quadruped_dyn.analysis.sweep import point_key

    by_key = dict(zip(sweep.keys, sweep.results, strict=True))
    stride_res = {k: by_key[point_key(p)] for k, p in stride_points.items()}
    energy_res = {k: by_key[point_key(p)] for k, p in energy_points.items()}

    grids = {}
    for g in settings.gaits:
        shape = (len(periods), len(speeds))
        grid = _Grid(
            periods=np.array(periods),
            speeds=np.array(speeds),
            P=np.full(shape, np.nan),
            E_e=np.full(shape, np.nan),
            E_m=np.full(shape, np.nan),
            stride=np.zeros(shape),
            feasible=np.zeros(shape, bool),
            stable=np.zeros(shape, bool),
        )
        for i, T in enumerate(periods):
            for j, V in enumerate(speeds):
                r = energy_res[(g, T, V)]
                S = energy_points[(g, T, V)]["stride"]
                grid.stride[i, j] = S
                grid.feasible[i, j] = r["feasible"]
                grid.stable[i, j] = stab.is_stable(g, T, S)
                for name in ("P", "E_e", "E_m"):
                    getattr(grid, name)[i, j] = r[name] if r[name] is not None else np.nan
                if not r["feasible"]:
                    grid.failure.append((T, V, r["failure"]))
        grids[g] = grid

    report = _assemble(
        settings=settings,
        robot=robot,
        stab=stab,
        speed_par=speed_par,
        analytic=analytic,
        periods=periods,
        speeds=speeds,
        stride_res=stride_res,
        grids=grids,
        alpha=alpha,
    )
    report["comparison"] = _comparison(
        compare_names,
        quick=settings.preset == "quick",
        directory=out / "compare",
        workers=workers,
        scheduler=scheduler,
        progress=progress,
    )
    figures = _figures(out, report, stab, speed_par, grids, periods, stride_res, settings)
    report["figures"] = figures
    report["runtime_s"] = time.perf_counter() - t_start
    report["sweep"] = {
        "directory": str(out / "sweep"),
        "points": len(sweep.keys),
        "cached": sweep.n_cached,
        "computed": sweep.n_computed,
    }
    report = _clean(report)
    # report.json holds results only: the same inputs give the same bytes whatever the run
    # (worker count, cache state, time taken); those run facts go to report.md and the caller
    stored = {k: v for k, v in report.items() if k != "runtime_s"}
    stored["sweep"] = {"directory": "sweep", "points": report["sweep"]["points"]}
    atomic_write(
        out / "report.json", json.dumps(stored, indent=2, sort_keys=False, allow_nan=False) + "\n"
    )
    atomic_write(out / "report.md", _markdown(report))
    return report


def _comparison(names, *, quick, directory, workers, scheduler, progress) -> dict:
    """The comparison table's rows, as a resumable sweep (one point per robot)."""
    from quadruped_dyn.analysis.criteria.compare import FROUDE, format_table
    from quadruped_dyn.analysis.sweep import engine_fingerprint, run_sweep

    recipe = (
        "criteria.compare.robot_criteria, the same recipe for every robot: standing posture "
        "(hip pitch axes at 0.85 l, knees bent), xi1limit = 10° and the trot calibration "
        "T_max(S = 0) = 0.8 s (Collie-2's experimental values, assumed for the others), "
        f"energy trots at the Froude number {FROUDE:g}; the sections above use the neutral "
        "posture (legs straight), so their values differ from this table's for the same robot"
    )
    if not names:
        return {
            "robots": [],
            "quick": quick,
            "froude": FROUDE,
            "rows": [],
            "table": None,
            "reason": "no robots to compare (compare='none')",
            "recipe": recipe,
        }
    points = [
        {"task": "compare", "engine": engine_fingerprint(), "robot": n, "quick": bool(quick)}
        for n in names
    ]
    res = run_sweep(
        report_point,
        points,
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="comparison",
    )
    rows = list(res.results)
    return {
        "robots": list(names),
        "quick": quick,
        "froude": FROUDE,
        "rows": rows,
        "table": format_table(rows),
        "recipe": recipe,
    }


def _assemble(
    *, settings, robot, stab, speed_par, analytic, periods, speeds, stride_res, grids, alpha
) -> dict:
    from planners.swing import max_speed_analysis, speed_limit_torque, stride_limit_torque
    from quadruped_dyn.analysis.criteria.energy_fit import (
        constancy_check,
        fit_energy_model,
        t_opt_grid,
        t_opt_model,
    )

    pace, trot = stab.pace, stab.trot
    J, l, U = speed_par.J, speed_par.l, speed_par.U_limit  # noqa: E741 (paper's symbols)

    # ---- analytic maximum speed per gait (alpha = 0.5 gaits): eq. 15 capped by stability
    pace_an = max_speed_analysis(U, J, l, pace.T_max)
    Ts = np.linspace(1e-3, stab.trot_T_max_at_S0, 4001)
    S_trot = np.array(
        [
            min(float(stride_limit_torque(U, J, l, T)), stab.max_stable_stride("trot", T), 2 * l)
            for T in Ts
        ]
    )
    V_trot = 2.0 * np.maximum(S_trot, 0.0) / Ts
    k = int(np.argmax(V_trot))
    trot_an = {"V_Gmax": float(V_trot[k]), "T": float(Ts[k]), "S": float(S_trot[k])}

    # ---- numeric maximum speed
    numeric = {}
    for g in settings.gaits:
        rows = [stride_res[(g, T)] for T in periods]
        V = [r["speed"] for r in rows]
        best = int(np.argmax(V))
        numeric[g] = {
            "periods": list(periods),
            "stride": [r["stride"] for r in rows],
            "speed": V,
            "P_at_max": [r["P"] for r in rows],
            "limited_by": [r["limited_by"] for r in rows],
            "failure": [r["failure"] for r in rows],
            "V_Gmax": V[best],
            "T_at_V_Gmax": periods[best],
            "eq15_speed": [float(speed_limit_torque(U, J, l, T)) for T in periods],
        }

    # ---- energy
    energy = {}
    for g in settings.gaits:
        grid = grids[g]
        ok = grid.feasible & np.isfinite(grid.P)
        TT, VV = np.meshgrid(grid.periods, grid.speeds, indexing="ij")
        entry = {
            "duty_factor": alpha[g],
            "n_points": int(grid.P.size),
            "n_feasible": int(ok.sum()),
            "n_feasible_stable": int((ok & grid.stable).sum()),
            "grid": {
                "periods": list(periods),
                "speeds": list(speeds),
                "P": grid.P.tolist(),
                "E_e": grid.E_e.tolist(),
                "E_m": grid.E_m.tolist(),
                "feasible": grid.feasible.tolist(),
                "stable": grid.stable.tolist(),
            },
        }
        ratio = grid.E_m[ok] / grid.E_e[ok]
        entry["E_m_over_E_e"] = {
            "median": float(np.median(ratio)) if ratio.size else math.nan,
            "max": float(np.max(ratio)) if ratio.size else math.nan,
        }
        if not ratio.size:
            entry["E_m_over_E_e"]["reason"] = "no feasible grid point"
        t_grid = {}
        for j, V in enumerate(speeds):
            T_best, interior = t_opt_grid(grid.periods, np.where(ok[:, j], grid.P[:, j], np.nan))
            t_grid[_speed_key(V)] = {
                "T_opt": T_best,
                "interior": interior,
                "n_periods": int(ok[:, j].sum()),
            }
        entry["T_opt_grid"] = t_grid
        if ok.sum() >= 4:
            fit = fit_energy_model(VV[ok], TT[ok], grid.P[ok])
            entry["coefficients"] = fit.coefficients
            entry["fit"] = {
                "r2": fit.r2,
                "rel_rms": fit.rel_rms,
                "max_rel_error": fit.max_rel_error,
                "n_points": fit.n_points,
                "active_bounds": list(fit.active_bounds),
            }
            entry["constancy"] = constancy_check(VV[ok], TT[ok], grid.P[ok])
            entry["T_opt"] = {_speed_key(V): t_opt_model(fit, V) for V in speeds}
            entry["P_model"] = np.where(ok, fit.predict(VV, TT).reshape(TT.shape), np.nan).tolist()
        else:
            entry["coefficients"] = dict.fromkeys(("C_sw", "C_up", "C_sp", "C_body"), math.nan)
            entry["fit"] = {"r2": math.nan, "rel_rms": math.nan, "n_points": int(ok.sum())}
            entry["T_opt"] = dict.fromkeys((_speed_key(V) for V in speeds), math.nan)
            entry["coefficients_reason"] = (
                f"{int(ok.sum())} feasible grid points; the four coefficients of eq. 23 need at "
                "least 4, so no fit and no model T_opt (null)"
            )
        if "coefficients_reason" not in entry:
            nulls = [V for V, x in entry["T_opt"].items() if x is None or not math.isfinite(x)]
            if nulls:
                entry["T_opt_reason"] = (
                    f"null at {', '.join(nulls)} m/s: the fitted P has no minimum in T there "
                    "(C_sp = 0: P falls for ever with T, or no positive root of dP/dT = 0)"
                )
        energy[g] = entry

    # ---- gait selection (conclusion 5, sec. 8.3.3): least P, stable and feasible, per speed
    selection = []
    for j, V in enumerate(speeds):
        best = {}
        for g in settings.gaits:
            grid = grids[g]
            mask = grid.feasible[:, j] & grid.stable[:, j] & np.isfinite(grid.P[:, j])
            if mask.any():
                i = int(np.nanargmin(np.where(mask, grid.P[:, j], np.nan)))
                best[g] = {"P": float(grid.P[i, j]), "T": float(grid.periods[i])}
        choice = min(best, key=lambda g: best[g]["P"]) if best else None
        selection.append({"speed": V, "gait": choice, "by_gait": best})

    is_paper_robot = robot.name == COLLIE2
    inputs = {
        "xi_limit_deg": settings.xi_limit_deg,
        "trot_T_max_at_S0": settings.trot_T_max_at_S0 if trot is not None else None,
        "note": "the paper's experimental values, inputs of the stability models"
        if is_paper_robot
        else "the paper's Collie-2 experimental values, assumed for this robot",
    }
    if trot is None:
        inputs["trot_T_max_at_S0_reason"] = (
            f"not used: {stab.trot_reason}; the input {settings.trot_T_max_at_S0:g} s calibrates "
            "the diagonal pendulum only"
        )
    pace_json = {
        "a": pace.pendulum.a,
        "b": pace.pendulum.b,
        "J": pace.pendulum.J,
        "saddle_deg": math.degrees(pace.pendulum.saddle),
        "xi_limit_deg": settings.xi_limit_deg,
        "T_max_eq10": pace.T_max_eq10,
        "T_max_exact": pace.T_max_exact,
    }
    if pace.T_max_exact is None:
        pace_json["T_max_exact_reason"] = pace.T_max_exact_reason
    if trot is not None:
        trot_json = {
            "T_max": {"0.0": trot.T_max(0.0), "0.06": trot.T_max(0.06)},
            "T_max_at_S0_input": settings.trot_T_max_at_S0,
            "xi_limit_deg": math.degrees(trot.pendulum.xi_limit),
            "a": trot.pendulum.a,
            "h": trot.pendulum.h,
            "curve": {
                "stride": np.linspace(0.0, 0.2, 41).tolist(),
                "T_max": [trot.T_max(S) for S in np.linspace(0.0, 0.2, 41)],
            },
        }
    else:
        trot_json = {
            "T_max": {"0.0": None, "0.06": None},
            "T_max_at_S0_input": None,
            "xi_limit_deg": None,
            "a": None,
            "h": None,
            "curve": None,
            "reason": "the diagonal pendulum of sec. 4.2 is not defined for point feet: its one "
            "tolerance is the sole's width across the support line, calibrated on a measured "
            "T_max(S = 0); this robot has no soles",
            "stability_cap": {"rule": stab.trot_rule, "T_max": stab.trot_T_max_at_S0},
        }
    report = {
        "robot": {
            "name": robot.name,
            "leg_length": l,
            "swing_inertia": J,
            "torque_limit": U,
            "mass": robot.mass,
        },
        "inputs": inputs,
        "settings": asdict(settings),
        "stability": {"pace": pace_json, "trot": trot_json},
        "max_speed": {
            "S_max": analytic.S_max,
            "V_Gmax": analytic.V_Gmax,
            "type": analytic.type,
            "T_speed_opt": analytic.T_speed_opt,
            "T_max_used": analytic.T_max,
            "T_max_source": "trot T_max at S = 0 (input)"
            if trot is not None
            else "trot stability cap for point feet: the pace T_max of eq. 10",
            "S_limit": analytic.S_limit,
            "by_gait": {g: numeric[g]["V_Gmax"] for g in settings.gaits},
            "by_gait_analytic": {
                "pace": pace_an.V_Gmax,
                "trot": trot_an["V_Gmax"],
                "trot_T": trot_an["T"],
                "trot_S": trot_an["S"],
            },
            "numeric": numeric,
        },
        "energy": energy,
        "gait_selection": selection,
    }
    if is_paper_robot:
        report["paper_comparison"] = _paper_table(report)
    else:
        report["paper_comparison"] = []
        report["paper_comparison_reason"] = (
            f"the paper's stated numbers are Collie-2's; {robot.name} is not compared with them"
        )
    report["grid_scaling"] = {
        "reference_leg_length": L_REF,
        "leg_length": l,
        "ratio": l / L_REF,
        "rule": "presets: periods and speeds x sqrt(l/0.3 m), strides and swing height x "
        "l/0.3 m, 4 significant digits; Collie-2's grid unscaled; overrides as given",
    }
    report["conclusions"] = _conclusions(report, stab, settings, periods, speeds, robot)
    return report


def _paper_table(rep: dict) -> list[dict]:
    pv = PAPER_VALUES
    st, ms, rb = rep["stability"], rep["max_speed"], rep["robot"]
    b_paper = 32.0 * math.radians(10.0) / pv["pace_T_max"] ** 2
    trot_topt = [v for v in rep["energy"].get("trot", {}).get("T_opt", {}).values()]
    trot_topt = [x for x in trot_topt if x is not None and math.isfinite(x)]
    rows = [
        ("U_limit [N m] (sec. 5)", pv["U_limit"], rb["torque_limit"], "URDF effort, from sec. 5"),
        (
            "J [kg m²] (sec. 5)",
            pv["J"],
            rb["swing_inertia"],
            "Pinocchio crba; URDF shank mass calibrated on it",
        ),
        ("l [m] (sec. 5)", pv["l"], rb["leg_length"], "Pinocchio, hip pitch to sole"),
        (
            "b [1/s²] (eq. 8; implied by eq. 10 with 10°, 0.85 s)",
            b_paper,
            st["pace"]["b"],
            "Pinocchio eq. 45; URDF hip_y calibrated on it",
        ),
        (
            "pace T_max [s] (eq. 10)",
            pv["pace_T_max"],
            st["pace"]["T_max_eq10"],
            "agreement by construction (hip_y calibration)",
        ),
        (
            "pace T_max [s] (exact pendulum)",
            pv["pace_T_max"],
            st["pace"]["T_max_exact"],
            "exact steady solution of eq. 8",
        ),
        (
            "trot T_max [s], S = 0 (input)",
            TROT_T_MAX_S0_PAPER,
            st["trot"]["T_max"]["0.0"],
            "input: the tolerance is calibrated on it",
        ),
        (
            "trot T_max [s], S = 6 cm (prediction)",
            pv["trot_T_max_S6"],
            st["trot"]["T_max"]["0.06"],
            "predicted by the diagonal pendulum",
        ),
        ("S_max [m] at T_max = 0.8 s (eq. 14)", pv["S_max"], ms["S_max"], "eq. 14"),
        ("type (sec. 5)", pv["type"], ms["type"], "S_max vs 2l"),
        (
            "T_opt trot [s] (median over speeds, model)",
            pv["T_opt_trot"],
            float(np.median(trot_topt)) if trot_topt else math.nan,
            "dP/dT = 0 of fitted eq. 23",
        ),
    ]
    out = []
    for name, paper, engine, note in rows:
        if isinstance(paper, str):
            rel = 0.0 if paper == engine else math.nan
        else:
            rel = _rel(float(engine), float(paper))
        out.append(
            {"quantity": name, "paper": paper, "engine": engine, "rel_diff": rel, "note": note}
        )
    return out


def _monotone(values, tol: float = 0.0) -> bool:
    v = np.asarray(values, dtype=float)
    return bool(v.size >= 2 and np.all(np.diff(v) > -tol))


_UNREACHABLE = re.compile(r"^(\w+): leg (\w+) cannot reach .*?: ([^:]+)$")


def _condition(failure: str) -> str:
    """A failure description without its margin or numbers, e.g. ``torque_limit FR_hip_pitch``.

    ``"torque_limit HL_hip_pitch by 0.12"`` -> ``"torque_limit HL_hip_pitch"``; an unreachable
    foot target (``"UnreachableTarget: leg FR cannot reach foot target (...) m at t = ... s:
    joint limits exceeded"``) -> ``"UnreachableTarget FR (joint limits exceeded)"``.
    """
    m = _UNREACHABLE.match(failure)
    if m:
        return f"{m.group(1)} {m.group(2)} ({m.group(3).strip()})"
    return failure.split(" by ")[0]


def _speed_limits(num: dict, gaits) -> set[str]:
    """Failing conditions (without their margins) at the V_Gmax period of each gait."""
    out = set()
    for g in gaits:
        d = num.get(g)
        if d is None:
            continue
        i = int(np.argmax(d["speed"]))
        if d["limited_by"][i] == "dynamics" and d["failure"][i]:
            out.add(_condition(d["failure"][i]))
    return out


def _conclusions(rep, stab, settings, periods, speeds, robot) -> list[dict]:
    out = []
    # (1) stability decreases with the period
    Tg = np.linspace(0.2, 1.2, 11)
    xi_exact = stab.pace.xi1_max(Tg)
    pace_text = (
        f"pace: the steady roll amplitude xi1max grows with T "
        f"({math.degrees(xi_exact[0]):.2f}° at {Tg[0]:.1f} s to "
        f"{math.degrees(xi_exact[-1]):.2f}° at {Tg[-1]:.1f} s, exact solution of eq. 8), "
        f"so T <= T_max = {stab.pace.T_max_eq10:.3f} s (eq. 10); "
    )
    if stab.trot is not None:
        trot_angle = [stab.trot.pendulum.final_angle(T, 0.0) for T in Tg]
        holds1 = bool(np.all(np.diff(xi_exact) > 0) and np.all(np.diff(trot_angle) > 0))
        trot_text = (
            f"trot: the diagonal "
            f"pendulum's "
            f"end-of-support angle grows as cosh(sqrt(a) T/2) "
            f"({math.degrees(trot_angle[0]):.2f}° to {math.degrees(trot_angle[-1]):.2f}°) and "
            f"T_max falls with the stride ({stab.trot.T_max(0.0):.3f} s at S = 0, "
            f"{stab.trot.T_max(0.06):.3f} s at 6 cm)."
        )
    else:
        holds1 = bool(np.all(np.diff(xi_exact) > 0))
        trot_text = (
            "trot: not assessed, the diagonal pendulum is not defined for point feet (no soles); "
            f"trot is capped at the pace T_max ({stab.trot_rule}), so the verdict rests on pace."
        )
    out.append({"id": 1, "holds": holds1, "evidence": pace_text + trot_text})
    # (2) longer period and wider stride increase the maximum speed
    num = rep["max_speed"]["numeric"]
    tol = settings.stride_tol
    parts, ok2, idx_by, grows = [], [], {}, {}
    for g, d in num.items():
        idx = [
            i for i, lim in enumerate(d["limited_by"]) if lim == "dynamics" and d["stride"][i] > 0
        ]
        idx_by[g] = idx
        if len(idx) >= 2:
            mono_s = _monotone([d["stride"][i] for i in idx], tol)
            strides = [d["stride"][i] for i in idx]
            grows[g] = mono_s and strides[-1] - strides[0] > tol
            # each speed is known to tol / (alpha T) (the bisection's bracket)
            a = rep["energy"][g]["duty_factor"]
            v = np.array([d["speed"][i] for i in idx])
            err = np.array([tol / (a * periods[i]) for i in idx])
            mono_v = bool(np.all(np.diff(v) > -(err[:-1] + err[1:])))
            # a real gain: more than the first speed's possible underestimate
            gain_ok = bool(v[-1] - v[0] > err[0])
            ok2.append(mono_s and mono_v and gain_ok)
            Ts = ", ".join(f"{d['periods'][i]:g}" for i in idx)
            Ss = ", ".join(f"{100 * d['stride'][i]:.1f}" for i in idx)
            Vs = ", ".join(f"{d['speed'][i]:.3f}" for i in idx)
            trend = (
                "increasing"
                if mono_s and mono_v and gain_ok
                else "not increasing beyond the bisection resolution"
            )
            i0, i1 = idx[0], idx[-1]
            gain = d["speed"][i1] / d["speed"][i0] if d["speed"][i0] > 0 else math.nan
            gain15 = d["eq15_speed"][i1] / d["eq15_speed"][i0]
            parts.append(
                f"{g}: over the torque/contact-limited periods {Ts} s the largest stride is "
                f"{Ss} cm and V_Gmax {Vs} m/s ({trend}; "
                f"x{gain:.2f} from {d['periods'][i0]:g} to {d['periods'][i1]:g} s, eq. 15: "
                f"x{gain15:.2f})"
            )
        else:
            parts.append(f"{g}: fewer than two torque-limited periods, no trend")
    holds2 = bool(ok2) and all(ok2)
    failing = [p.split(":")[0] for p in parts if "not increasing" in p]
    for g in failing:
        conds = sorted({_condition(num[g]["failure"][i]) for i in idx_by[g]})
        trend = (
            "the largest stride grows with T but not as fast as T, so the speed S/(alpha T) "
            "stays flat"
            if grows[g]
            else "the largest stride does not grow with T beyond the bisection resolution, so "
            "the speed S/(alpha T) falls"
        )
        parts.append(
            f"Does not hold for {g}: {trend}; the failing conditions at the stride limit are "
            f"{', '.join(conds)} (eq. 13's T^2 law counts the swing inertia alone)"
        )
    out.append(
        {
            "id": 2,
            "holds": holds2,
            "evidence": "; ".join(parts) + ". Eq. 15 predicts V_G <= U l T/(24 J), linear in T.",
        }
    )
    # (3) a period maximizes the speed
    parts, ok3 = [], []
    for g in ("trot", "pace"):
        if g not in num:
            continue
        d = num[g]
        i = int(np.argmax(d["speed"]))
        interior = d["speed"][i] > d["speed"][-1] and d["speed"][i] > 0
        ok3.append(interior)
        after = d["limited_by"][i + 1] if i + 1 < len(periods) else "end of grid"
        parts.append(
            f"{g}: V_Gmax = {d['speed'][i]:.3f} m/s at T = {d['periods'][i]:g} s, "
            f"{d['speed'][-1]:.3f} m/s at the longest period {d['periods'][-1]:g} s "
            f"(beyond the maximum: {after})"
        )
    an = rep["max_speed"]
    holds3 = bool(ok3) and all(ok3)
    if an["type"] == "a":
        typed = (
            f"type a (S_max = {an['S_max']:.3f} m vs 2l = {an['S_limit']:.3f} m), so the "
            f"speed-maximizing period is T_max (point A), not eq. 18's {an['T_speed_opt']:.3f} s"
        )
    else:
        typed = (
            f"type b (S_max = {an['S_max']:.3f} m vs 2l = {an['S_limit']:.3f} m), so the stride "
            f"limit 2l binds and eq. 18's period {an['T_speed_opt']:.3f} s maximizes the speed "
            "(point B) when it is below T_max"
        )
    if stab.trot is not None:
        trot_end = (
            "the trot pendulum makes the stable stride "
            f"shrink with T, so trot's maximum is where the torque and stability limits cross "
            f"(T = {an['by_gait_analytic']['trot_T']:.3f} s analytically)."
        )
    else:
        trot_end = (
            "trot is capped at the pace T_max (point feet), its analytic maximum is at "
            f"T = {an['by_gait_analytic']['trot_T']:.3f} s."
        )
    out.append(
        {
            "id": 3,
            "holds": holds3,
            "evidence": "; ".join(parts) + f". Analytic: {typed}; {trot_end}",
        }
    )
    # (4) a period minimizes the energy for a given speed
    parts, ok4 = [], []
    for g in ("trot", "pace", "crawl"):
        e = rep["energy"].get(g)
        if e is None:
            continue
        rows = [(V, d) for V, d in e["T_opt_grid"].items() if d["n_periods"] >= 3]
        interior = [V for V, d in rows if d["interior"]]
        if g in ("trot", "pace"):
            ok4.append(bool(rows) and len(interior) * 2 >= len(rows))
        model = ", ".join(f"{V}: {_fmt(x, 3)}" for V, x in e["T_opt"].items() if x is not None)
        parts.append(
            f"{g}: interior grid minimum of P in T at {len(interior)}/{len(rows)} speeds with >= 3 "
            f"feasible periods; T_opt of the fit [m/s: s] {model}"
        )
    holds4 = bool(ok4) and all(ok4)
    out.append({"id": 4, "holds": holds4, "evidence": "; ".join(parts) + "."})
    # (5) trot for energy, pace for maximum speed
    grid_t, grid_p = rep["energy"].get("trot"), rep["energy"].get("pace")
    wins = total = 0
    if grid_t and grid_p:
        Pt, Pp = np.array(grid_t["grid"]["P"], float), np.array(grid_p["grid"]["P"], float)
        st_t = np.array(grid_t["grid"]["stable"]) & np.array(grid_t["grid"]["feasible"])
        st_p = np.array(grid_p["grid"]["stable"]) & np.array(grid_p["grid"]["feasible"])
        both = st_t & st_p & np.isfinite(Pt) & np.isfinite(Pp)
        total = int(both.sum())
        wins = int((Pt[both] < Pp[both]).sum())
    vt = rep["max_speed"]["by_gait"].get("trot", math.nan)
    vp = rep["max_speed"]["by_gait"].get("pace", math.nan)

    def resolution(g: str) -> float:  # bisection bracket of V_Gmax, tol / (alpha T)
        d = num.get(g)
        if d is None:
            return math.nan
        i = int(np.argmax(d["speed"]))
        return tol / (rep["energy"][g]["duty_factor"] * d["periods"][i])

    res_v = resolution("trot")  # the bisection under-estimates by at most this
    energy_ok = total > 0 and wins * 2 > total
    speed_ok = vp - vt > res_v
    an = rep["max_speed"]["by_gait_analytic"]
    sel = [s["gait"] for s in rep["gait_selection"]]
    holds5 = bool(energy_ok and speed_ok)
    why = []
    if not energy_ok:
        why.append("trot is not the cheaper of trot and pace")
    if not speed_ok:
        held = _speed_limits(num, ("trot", "pace"))
        hip_pitch = {f"torque_limit {joints[1]}" for joints in robot.leg_joints.values()}
        if held and all(c in hip_pitch for c in held):
            cause = "both are held by the hip pitch torque limit far below eq. 15"
        else:
            cause = "their largest strides are held by " + (
                ", ".join(sorted(held)) if held else "the stability limits or the search top"
            )
        why.append(
            f"pace's full-dynamics V_Gmax exceeds trot's by {vp - vt:+.4f} m/s, not more than "
            f"trot's bisection resolution {res_v:.4f} m/s: {cause}, so pace's longer stable "
            "periods buy no speed in this model"
        )
    out.append(
        {
            "id": 5,
            "holds": holds5,
            "evidence": (
                f"energy: trot has the lower P at {wins}/{total} (speed, period) points where "
                f"both trot and pace are feasible and stable; speed: full-dynamics V_Gmax pace "
                f"{vp:.3f} m/s, trot {vt:.3f} m/s (trot's resolution {res_v:.4f} m/s); eq. 15 "
                f"capped by stability: pace {an['pace']:.3f} m/s, trot {an['trot']:.3f} m/s. "
                "Gait of least P per speed (stable, within limits): "
                + ", ".join(f"{s['speed']:g} m/s: {s['gait']}" for s in rep["gait_selection"])
                + ("" if all(sel) else " (None: no gait stable and within limits)")
                + (
                    "; the static crawl is the cheapest at the speeds where it is chosen, unlike "
                    "sec. 8.3.1 (the statement itself compares trot and pace)"
                    if "crawl" in sel
                    else ""
                )
                + "."
                + (f" Does not hold: {'; '.join(why)}." if why else "")
            ),
        }
    )
    for c in out:
        c["statement"] = CONCLUSIONS[c["id"] - 1]
    return [
        {"id": c["id"], "statement": c["statement"], "holds": c["holds"], "evidence": c["evidence"]}
        for c in out
    ]


# ---- figures ------------------------------------------------------------------------------------


def _figures(out, rep, stab, speed_par, grids, periods, stride_res, settings) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from planners.swing import speed_limit_torque

    files = {}
    gaits = list(grids)
    colors = {"trot": "tab:blue", "pace": "tab:red", "crawl": "tab:green"}

    # P versus V_G per gait, one curve per period, with the maximum-speed end point (sec. 7)
    fig, axes = plt.subplots(1, len(gaits), figsize=(5 * len(gaits), 4), squeeze=False)
    cmap = plt.get_cmap("viridis")
    for ax, g in zip(axes[0], gaits, strict=True):
        grid = grids[g]
        num = rep["max_speed"]["numeric"][g]
        for i, T in enumerate(periods):
            c = cmap(i / max(1, len(periods) - 1))
            m = grid.feasible[i] & np.isfinite(grid.P[i]) & grid.stable[i]
            V, P = list(grid.speeds[m]), list(grid.P[i][m])
            vmax, pmax = num["speed"][i], num["P_at_max"][i]
            if vmax and pmax is not None and math.isfinite(pmax) and vmax > 0:
                V.append(vmax)
                P.append(pmax)
                ax.plot([vmax], [pmax], "o", color=c, mfc="white")
            if V:
                order = np.argsort(V, kind="stable")
                V, P = np.array(V)[order], np.array(P)[order]
                ax.plot(V, P, "-", marker=".", color=c, label=f"T = {T:g} s")
        ax.set_title(f"{g} (α = {rep['energy'][g]['duty_factor']:g})")
        ax.set_xlabel("V_G [m/s]")
        ax.set_ylabel("P [J/m]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "no feasible, stable walk", transform=ax.transAxes, ha="center")
    fig.suptitle("Energy consumption P (eq. 22); open circle: maximum speed of the period")
    fig.tight_layout()
    files["energy"] = _save(fig, out / "energy_P_vs_speed.png")

    # V_Gmax versus T with eq. 15 and the torque and stride limits
    J, l, U = speed_par.J, speed_par.l, speed_par.U_limit  # noqa: E741 (paper's symbols)
    Tl = np.linspace(0.2, max(periods) * 1.05, 200)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    ax.plot(Tl, speed_limit_torque(U, J, l, Tl), "k--", label="eq. 15: U_limit l T / (24 J)")
    ax.plot(Tl, 4 * l / Tl, "k:", label="stride limit S = 2l: V = 4l/T")
    if stab.trot is not None:
        trot_stable = [2 * max(stab.trot.max_stable_stride(T), 0) / T for T in Tl]
        ax.plot(
            Tl,
            trot_stable,
            color="tab:blue",
            ls="-.",
            lw=1,
            label="trot stability: 2 S_stable(T)/T",
        )
    else:
        ax.axvline(
            stab.trot_T_max_at_S0,
            color="tab:blue",
            ls=(0, (1, 4)),
            lw=2,
            label="trot cap (point feet: pace T_max)",
        )
    ax.axvline(stab.pace.T_max_eq10, color="tab:red", ls="-.", lw=1, label="pace T_max (eq. 10)")
    for g in gaits:
        num = rep["max_speed"]["numeric"][g]
        ax.plot(periods, num["speed"], "o-", color=colors[g], label=f"{g}: full dynamics")
    ax.set_ylim(0, 1.3 * max(max(rep["max_speed"]["numeric"][g]["speed"]) for g in gaits) + 0.05)
    ax.set_xlabel("T [s]")
    ax.set_ylabel("V_Gmax [m/s]")
    ax.set_title("Maximum speed versus period (sec. 5)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    files["max_speed"] = _save(fig, out / "max_speed_vs_period.png")

    # pace phase plot of eq. 8, lines a and b (sec. 4.3)
    pend = stab.pace.pendulum
    line_a, line_b = pend.phase_lines(stab.pace.T_max_eq10)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.plot(
        np.degrees(line_a.xi1),
        np.degrees(line_a.xi1_dot),
        "b-",
        label=f"line a: steady walk, T = {stab.pace.T_max_eq10:.3f} s",
    )
    ax.plot(
        np.degrees(line_b.xi1),
        np.degrees(line_b.xi1_dot),
        "r-",
        label="line b: falls (1.1 × separatrix rate)",
    )
    ax.axvline(math.degrees(pend.saddle), color="k", ls=":", label="b/a (saddle)")
    ax.axvline(
        settings.xi_limit_deg,
        color="g",
        ls="--",
        label="ξ1limit (input)" if rep["robot"]["name"] == COLLIE2 else "ξ1limit (assumed)",
    )
    ax.set_xlabel("ξ1 [deg]")
    ax.set_ylabel("dξ1/dt [deg/s]")
    ax.set_title("Pace roll pendulum, eq. 8: ξ1'' = a ξ1 − b")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    files["pace_phase"] = _save(fig, out / "pace_phase_plot.png")

    # trot T_max versus stride
    curve = rep["stability"]["trot"]["curve"]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if stab.trot is not None:
        ax.plot(100 * np.array(curve["stride"]), curve["T_max"], "b-", label="diagonal pendulum")
        ax.plot([0], [settings.trot_T_max_at_S0], "ks", mfc="white", label="paper, S = 0 (input)")
        if rep["robot"]["name"] == COLLIE2:
            ax.plot([6], [PAPER_VALUES["trot_T_max_S6"]], "k^", label="paper, S = 6 cm")
        ax.plot([6], [stab.trot.T_max(0.06)], "bo", label="prediction, S = 6 cm")
    else:
        S_top = 100 * settings.stride_search_max
        ax.plot(
            [0, S_top],
            [stab.trot_T_max_at_S0] * 2,
            "b--",
            label="cap used: pace T_max, eq. 10 (assumed rule)",
        )
        ax.text(
            0.5,
            0.35,
            "diagonal pendulum not defined for point feet\n(its tolerance is the sole width)",
            transform=ax.transAxes,
            ha="center",
            fontsize=9,
        )
        ax.set_ylim(0, 1.3 * stab.trot_T_max_at_S0)
    ax.set_xlabel("S [cm]")
    ax.set_ylabel("T_max [s]")
    ax.set_title("Trot maximum period versus stride (sec. 4.2)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files["trot_T_max"] = _save(fig, out / "trot_T_max_vs_stride.png")

    # gait selection: least P per speed among stable, feasible gaits
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for g in gaits:
        pts = [
            (s["speed"], s["by_gait"][g]["P"]) for s in rep["gait_selection"] if g in s["by_gait"]
        ]
        if pts:
            ax.plot(
                *zip(*pts, strict=True),
                "o-",
                color=colors[g],
                alpha=0.6,
                label=f"{g}: least P over stable periods",
            )
    for s in rep["gait_selection"]:
        if s["gait"]:
            ax.plot(
                [s["speed"]], [s["by_gait"][s["gait"]]["P"]], "*", ms=14, color=colors[s["gait"]]
            )
    for g in gaits:
        v = rep["max_speed"]["by_gait"][g]
        ax.axvline(v, color=colors[g], ls=":", lw=1)
    ax.set_yscale("log")
    ax.set_xlabel("V_G [m/s]")
    ax.set_ylabel("P [J/m]")
    ax.set_title("Gait selection (sec. 8.3.3): ★ = chosen gait; dotted: V_Gmax")
    ax.grid(True, which="both", alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    fig.tight_layout()
    files["gait_selection"] = _save(fig, out / "gait_selection.png")
    plt.close("all")
    return files


def _save(fig, path: Path) -> str:
    png = {"format": "png", "dpi": 110, "metadata": {"Software": None}}
    atomic_write(path, lambda fh: fig.savefig(fh, **png))
    return path.name


# ---- markdown ----------------------------------------------------------------------------------


def _markdown(rep: dict) -> str:
    st, ms, rb, inp = rep["stability"], rep["max_speed"], rep["robot"], rep["inputs"]
    L = []
    w = L.append
    w("# Reproduction of Kimura, Shimoyama and Miura, sec. 4-8, with quadruped_dyn\n")
    w(
        f"Robot `{rb['name']}`; settings preset `{rep['settings']['preset']}` "
        f"({rep['settings']['samples_per_cycle']} samples per cycle, {rep['settings']['cycles']} "
        f"cycle(s), μ = {rep['settings']['mu']}); computed in {rep['runtime_s']:.0f} s. Every "
        "number below is computed by the engine (Pinocchio models, planned whole-body walks, "
        "QP torques), except the inputs of the next section.\n"
    )
    paper_robot = rb["name"] == COLLIE2
    trot_defined = st["trot"]["T_max"]["0.0"] is not None
    if not paper_robot:
        sc = rep["grid_scaling"]
        w(
            f"Grid scaled to the robot: l / l_ref = {sc['leg_length']:.4f} m / "
            f"{sc['reference_leg_length']:g} m = {sc['ratio']:.4f} ({sc['rule']}): periods "
            f"{', '.join(f'{T:g}' for T in rep['settings']['periods'])} s, speeds "
            f"{', '.join(f'{V:g}' for V in rep['settings']['speeds'])} m/s, swing height "
            f"{rep['settings']['swing_height']:g} m.\n"
        )
    assumed = "" if paper_robot else " (the paper's Collie-2 value, assumed for this robot)"
    w(
        "## Inputs (the paper's experimental values)\n"
        if paper_robot
        else "## Inputs (the paper's Collie-2 experimental values, assumed for this robot)\n"
    )
    w("| input | value | where it is used |\n|---|---|---|")
    w(
        f"| ξ1limit, pace limit angle (sec. 4.3) — **INPUT**{assumed} | "
        f"{inp['xi_limit_deg']:g}° | pace T_max by eq. 10 and the exact pendulum |"
    )
    if trot_defined:
        w(
            f"| trot T_max at S = 0 (sec. 4.2) — **INPUT**{assumed} | "
            f"{inp['trot_T_max_at_S0']:g} s | "
            "calibrates the one tolerance of the trot pendulum; also the T_max of eq. 14 "
            "(the paper's use) |\n"
        )
    else:
        w(
            f"| trot T_max at S = 0 (sec. 4.2) — **INPUT**{assumed} | n/a | "
            f"{inp.get('trot_T_max_at_S0_reason', '')} |\n"
        )
    w("## Robot (Pinocchio)\n")
    if paper_robot:
        w(f"- leg length l (hip pitch axis to sole) = {rb['leg_length']:.4f} m")
    else:
        w(
            f"- leg length l (maximal sagittal reach, hip pitch axis to foot) = "
            f"{rb['leg_length']:.4f} m"
        )
    w(f"- swing-leg inertia J about the hip pitch axis = {rb['swing_inertia']:.5f} kg m²")
    w(f"- U_limit (hip pitch effort) = {rb['torque_limit']:.3f} N m; mass = {rb['mass']:.3f} kg\n")
    w("## Stability (sec. 4)\n")
    p = st["pace"]
    if p["T_max_exact"] is not None:
        w(
            f"Pace pendulum (eq. 8, 45): a = {p['a']:.3f} 1/s², b = {p['b']:.3f} 1/s², "
            f"b/a = {p['saddle_deg']:.2f}°. With ξ1limit = {p['xi_limit_deg']:g}° "
            f"({'input' if paper_robot else 'assumed'}): "
            f"T_max = {p['T_max_eq10']:.4f} s by eq. 10, {p['T_max_exact']:.4f} s by the exact "
            "steady solution (the a ξ1 term opposes b, so the linearised eq. 10 is "
            "conservative). The stability limit used for pace below is eq. 10.\n"
        )
    else:
        w(
            f"Pace pendulum (eq. 8, 45): a = {p['a']:.3f} 1/s², b = {p['b']:.3f} 1/s², "
            f"b/a = {p['saddle_deg']:.2f}°. With ξ1limit = {p['xi_limit_deg']:g}° (assumed): "
            f"T_max = {p['T_max_eq10']:.4f} s by eq. 10; exact T_max: n/a "
            f"({p['T_max_exact_reason']}). The stability limit used for pace below is eq. 10.\n"
        )
    t = st["trot"]
    if trot_defined:
        w(
            f"Trot diagonal pendulum: a = {t['a']:.3f} 1/s², CoM height {t['h']:.3f} m; tolerance "
            f"calibrated on T_max(S = 0) = {t['T_max_at_S0_input']:g} s "
            f"({'input' if paper_robot else 'assumed'}) gives a limit angle "
            f"{t['xi_limit_deg']:.2f}°, and **predicts** T_max(S = 6 cm) = "
            f"{t['T_max']['0.06']:.4f} s" + (" (paper: 0.6 s).\n" if paper_robot else ".\n")
        )
    else:
        w(
            f"Trot diagonal pendulum: T_max n/a — {t['reason']}. Stability cap of trot used "
            f"below: {t['stability_cap']['rule']}: T_max = {t['stability_cap']['T_max']:.4f} s "
            "at every stride.\n"
        )
    w("![pace phase plot](pace_phase_plot.png)\n![trot T_max](trot_T_max_vs_stride.png)\n")
    w("## Maximum speed (sec. 5)\n")
    w(
        f"Analytic (eq. 14-19) with T_max = {ms['T_max_used']:g} s: S_max = {ms['S_max']:.4f} "
        f"m, V_Gmax = {ms['V_Gmax']:.4f} m/s (eq. 17), type {ms['type']} (2l = "
        f"{ms['S_limit']:.3f} m), "
        f"eq. 18 period {ms['T_speed_opt']:.4f} s. Per gait, eq. 15 capped by stability: pace "
        f"{ms['by_gait_analytic']['pace']:.4f} m/s, trot {ms['by_gait_analytic']['trot']:.4f} m/s "
        f"(at T = {ms['by_gait_analytic']['trot_T']:.3f} s).\n"
    )
    w(
        "Full dynamics (largest stride with every QP sample feasible — torque limits, unilateral, "
        "friction, centre of pressure — and the period stable; bisection):\n"
    )
    w("| gait | T [s] | S [m] | V_Gmax [m/s] | eq. 15 [m/s] | limited by | failing condition |")
    w("|---|---|---|---|---|---|---|")
    for g, d in ms["numeric"].items():
        for i, T in enumerate(d["periods"]):
            w(
                f"| {g} | {T:g} | {_fmt(d['stride'][i])} | {_fmt(d['speed'][i])} | "
                f"{_fmt(d['eq15_speed'][i])} | {d['limited_by'][i]} | {d['failure'][i] or ''} |"
            )
    w("")
    w("![max speed](max_speed_vs_period.png)\n")
    w("## Energy consumption (sec. 6-7)\n")
    w(
        "Joule-optimal QP torques (objective eq. 21), E_e per cycle (eq. 21), P = E_e/(V_G T) "
        "(eq. 22); eq. 23 fitted by least squares on relative residuals with coefficients ≥ 0.\n"
    )
    w("| gait | C_sw | C_up | C_sp | C_body | R² | rel. RMS | points |")
    w("|---|---|---|---|---|---|---|---|")
    for g, e in rep["energy"].items():
        c, f = e["coefficients"], e["fit"]
        w(
            f"| {g} | {_fmt(c['C_sw'])} | {_fmt(c['C_up'])} | {_fmt(c['C_sp'])} | "
            f"{_fmt(c['C_body'])} | {_fmt(f['r2'])} | {_fmt(f.get('rel_rms'))} | "
            f"{e['n_feasible']}/{e['n_points']} |"
        )
    w("")
    medians = [e["E_m_over_E_e"]["median"] for e in rep["energy"].values()]
    medians = [x for x in medians if x is not None]
    w(
        "Kinetic energy (eq. 20) against Joule loss (eq. 21), sec. 6.1: E_m / E_e over the "
        "feasible grid, median (max): "
        + ", ".join(
            f"{g} {_fmt(e['E_m_over_E_e']['median'], 3)} ({_fmt(e['E_m_over_E_e']['max'], 3)})"
            for g, e in rep["energy"].items()
        )
        + (
            " — the Joule loss dominates, as the paper finds for Collie-2 (sec. 6.1).\n"
            if medians and max(medians) < 1.0
            else " — the Joule loss does not dominate everywhere, unlike the paper's finding.\n"
        )
    )
    w(
        "Constancy of the coefficients (paper App. D): refit on sub-grids; largest relative "
        "deviation from the full fit, and correlation of the residuals with T and V_G:\n"
    )
    w("| gait | C_sw | C_up | C_sp | C_body | corr(res, T) | corr(res, V) |")
    w("|---|---|---|---|---|---|---|")
    for g, e in rep["energy"].items():
        k = e.get("constancy")
        if k:
            d = k["max_rel_deviation"]
            w(
                f"| {g} | {_fmt(d['C_sw'], 3)} | {_fmt(d['C_up'], 3)} | {_fmt(d['C_sp'], 3)} | "
                f"{_fmt(d['C_body'], 3)} | {_fmt(k['residual_corr_T'], 3)} | "
                f"{_fmt(k['residual_corr_V'], 3)} |"
            )
    w("")
    for g, e in rep["energy"].items():
        k = e.get("constancy")
        if not k:
            continue
        dev = {c: x for c, x in k["max_rel_deviation"].items() if x is not None}
        const = [c for c, x in dev.items() if x <= 0.2]
        vary = [c for c, x in dev.items() if x > 0.2]
        w(
            f"- {g}: constant within 20 % over the sub-grids: {', '.join(const) or 'none'}; "
            f"varying by more: {', '.join(vary) or 'none'}."
        )
    w("")
    w(
        "T_opt per speed, from dP/dT = 0 of the fit (model) and from the grid (parabolic "
        "refinement; `end` = minimum at the end of the feasible periods):\n"
    )
    w("| gait | V_G [m/s] | T_opt model [s] | T_opt grid [s] |\n|---|---|---|---|")
    for g, e in rep["energy"].items():
        for V, x in e["T_opt"].items():
            gr = e["T_opt_grid"][V]
            tag = "" if gr["interior"] else " (end)"
            w(f"| {g} | {V} | {_fmt(x)} | {_fmt(gr['T_opt'])}{tag if gr['T_opt'] else ''} |")
    w("")
    w("![energy](energy_P_vs_speed.png)\n")
    w("## Gait selection (sec. 8.3.3)\n")
    w("| V_G [m/s] | gait of least P (stable, within limits) | P [J/m] | at T [s] |")
    w("|---|---|---|---|")
    for s in rep["gait_selection"]:
        g = s["gait"]
        if g:
            w(
                f"| {s['speed']:g} | {g} | {_fmt(s['by_gait'][g]['P'])} | "
                f"{_fmt(s['by_gait'][g]['T'])} |"
            )
        else:
            w(f"| {s['speed']:g} | none | — | — |")
    w("\n![gait selection](gait_selection.png)\n")
    w("## The paper's numbers and the engine's\n")
    if rep["paper_comparison"]:
        w("| quantity | paper | engine | rel. diff | note |\n|---|---|---|---|---|")
        for r in rep["paper_comparison"]:
            w(
                f"| {r['quantity']} | {_fmt(r['paper'])} | {_fmt(r['engine'])} | "
                f"{_fmt(r['rel_diff'], 3)} | {r['note']} |"
            )
    else:
        w(f"n/a: {rep.get('paper_comparison_reason', '')}.")
    w("")
    cmp_ = rep.get("comparison")
    if cmp_ is not None:
        w("## Comparison across robots\n")
        if cmp_["rows"]:
            w(
                f"Robots: {', '.join(cmp_['robots'])} "
                f"({'quick' if cmp_['quick'] else 'full'} recipe). {cmp_['recipe']}.\n"
            )
            w(cmp_["table"] + "\n")
        else:
            w(f"n/a: {cmp_['reason']}.\n")
    w("## The five conclusions of the abstract\n")
    for c in rep["conclusions"]:
        w(
            f"{c['id']}. *{c['statement']}* — **{'holds' if c['holds'] else 'does not hold'}** "
            f"for this model. {c['evidence']}\n"
        )
    return "\n".join(L) + "\n"
