r"""Simulated proof of the report's key walks: do they walk in MuJoCo? (``"simulation"``).

For every gait of the report two walks are simulated with floor contacts
(:func:`quadruped_dyn.mujoco_sim.simulate_mujoco`: unilateral frictional soles, the planned
Joule-optimal torques plus the small joint PD of :meth:`~quadruped_dyn.mujoco_sim.PDGains.scaled`,
torques clipped at the limits, the "paper" 5-DoF base):

* the **maximum-speed walk**: the full-dynamics bisection's largest feasible, stable stride at the
  period of the gait's highest speed (sec. 5, ``max_speed.numeric``);
* the **T_opt walk**: at the fastest speed of the grid where the gait has a stable, feasible walk,
  its period of least P (sec. 8.3.3, ``gait_selection[*].by_gait``), a walk of the energy grid.

Each is re-planned from its sweep parameters (the same walk, bit for bit) and simulated for
:data:`CYCLES` periods (:data:`CYCLES_QUICK` in the quick preset, to keep its time small), one
resumable sweep point each (``DIR/simulation``).

**Walks** (:func:`verdict`): all of the following, thresholds fixed before any run and scaled by
the leg length l (Collie-2: l = 0.3 m):

* no fall (:class:`~quadruped_dyn.mujoco_sim.FallCriteria`): base height within
  :data:`HEIGHT_ERROR_REL` l of the plan, roll and pitch within 0.35 rad (20°), no part other than a
  sole touching the floor, over every cycle;
* forward progress at least :data:`PROGRESS_MIN` of the plan's;
* base position drift from the plan at most :data:`DRIFT_MAX_REL` l at every sample;
* foot slip at most :data:`SLIP_MAX_REL` l in every planned stance (from where the foot touched);
* the Joule loss of eq. (21) per cycle with the applied torques within a factor
  :data:`JOULE_RATIO_MAX` of the plan's (the PD and the contacts did not change the energy picture).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadruped_dyn.analysis.report._format import json_safe

if TYPE_CHECKING:
    from quadruped_dyn.analysis.report.model import Report

__all__ = [
    "CYCLES",
    "CYCLES_QUICK",
    "Simulation",
    "SimulatedWalk",
    "key_walks",
    "run",
    "simulate_point",
    "verdict",
]

CYCLES = 5
"""Periods simulated per walk in the full report."""
CYCLES_QUICK = 2
"""Periods simulated per walk in the quick preset (time: 2 × 6 walks instead of 5 × 6)."""
TIMESTEP_MAX = 5e-4
"""Largest MuJoCo step [s]; the step is the sample spacing divided by the least integer that
brings it below this (MuJoCo needs it to divide the spacing)."""
HEIGHT_ERROR_REL = 0.05 / 0.3
"""Fall: |base height − planned| beyond this × l (5 cm for Collie-2) [-]."""
TILT_MAX = 0.35
"""Fall: |roll| or |pitch| beyond this [rad] (20°)."""
PROGRESS_MIN = 0.5
"""Walks: forward progress at least this fraction of the plan's [-]."""
DRIFT_MAX_REL = 0.25
"""Walks: base position drift from the plan at most this × l at every sample [-] (7.5 cm)."""
SLIP_MAX_REL = 0.05
"""Walks: a foot's slip in one stance at most this × l [-] (1.5 cm for Collie-2)."""
JOULE_RATIO_MAX = 2.0
"""Walks: simulated / planned Joule loss per cycle between 1/this and this [-]."""

_FIGURES = (
    "survived_cycles",
    "fell",
    "fall_reason",
    "progress",
    "planned_progress",
    "drift_position_max",
    "drift_attitude_max",
    "slip_max",
    "slip_mean",
    "liftoff",
    "pd_share",
    "saturation",
    "joule_sim",
    "joule_plan",
)


def thresholds(leg_length: float) -> dict[str, float]:
    """The verdict's thresholds for a leg length l [m] (module docstring), SI units."""
    return {
        "height_error_max": HEIGHT_ERROR_REL * leg_length,
        "tilt_max": TILT_MAX,
        "progress_min_fraction": PROGRESS_MIN,
        "drift_position_max": DRIFT_MAX_REL * leg_length,
        "slip_max": SLIP_MAX_REL * leg_length,
        "joule_ratio_max": JOULE_RATIO_MAX,
    }


def verdict(figures: dict[str, Any], leg_length: float) -> tuple[bool, tuple[str, ...]]:
    """Whether a simulated walk walks, and the checks it failed (module docstring).

    Args:
        figures: A :func:`simulate_point` result without ``error`` (lengths [m], energies [J]).
        leg_length: l [m], > 0, the scale of the thresholds.

    Returns:
        (walks, failed checks in words, empty when it walks).
    """
    th = thresholds(leg_length)
    failed = []
    if figures["fell"]:
        failed.append(f"fell ({figures['fall_reason']})")
    planned = float(figures["planned_progress"])
    if not float(figures["progress"]) >= th["progress_min_fraction"] * planned:
        failed.append(
            f"progress {figures['progress']:.4f} m < {PROGRESS_MIN:g} × planned {planned:.4f} m"
        )
    if not float(figures["drift_position_max"]) <= th["drift_position_max"]:
        failed.append(
            f"base drift {figures['drift_position_max']:.4f} m > {th['drift_position_max']:.4f} m"
        )
    if not float(figures["slip_max"]) <= th["slip_max"]:
        failed.append(f"foot slip {figures['slip_max']:.4f} m > {th['slip_max']:.4f} m")
    ratio = _ratio(figures)
    if not (1.0 / JOULE_RATIO_MAX <= ratio <= JOULE_RATIO_MAX):
        failed.append(
            f"Joule ratio {ratio:.3g} outside [{1 / JOULE_RATIO_MAX:g}, {JOULE_RATIO_MAX:g}]"
        )
    return not failed, tuple(failed)


def _ratio(figures: dict[str, Any]) -> float:
    plan = float(figures["joule_plan"])
    return float(figures["joule_sim"]) / plan if plan > 0 else math.nan


def timestep(period: float, samples_per_cycle: int) -> float:
    """The MuJoCo step [s]: the sample spacing over the least integer bringing it ≤ 5e-4 s."""
    spacing = period / samples_per_cycle
    return spacing / math.ceil(spacing / TIMESTEP_MAX - 1e-9)


def simulate_point(params: dict[str, Any]) -> dict[str, Any]:
    """Sweep point function: re-plan a walk point and simulate it in MuJoCo.

    Args:
        params: A walk point (:func:`quadruped_dyn.analysis.sweep.walk_params`) with
            ``task = "simulate"``, ``sim_cycles`` (periods, >= 1), ``timestep`` [s] and
            ``height_error`` [m] (the fall criterion on the base height).

    Returns:
        The figures of :class:`~quadruped_dyn.mujoco_sim.SimulationReport` (lengths [m], angles
        [rad], energies per cycle [J], shares [-]) named as in ``_FIGURES``, or ``{"error": ...}``
        when the walk cannot be planned, is not feasible or cannot be simulated (e.g. a robot
        whose base MuJoCo does not map).
    """
    from quadruped_dyn.analysis.sweep import evaluate_walk, point_robot
    from quadruped_dyn.exceptions import QuadrupedDynError
    from quadruped_dyn.mujoco_sim import FallCriteria, simulate_mujoco

    walk = {k: v for k, v in params.items() if k not in ("sim_cycles", "timestep", "height_error")}
    walk["task"] = "walk"
    robot = point_robot(walk)
    try:
        res = evaluate_walk(walk)
    except QuadrupedDynError as exc:
        return {"error": f"{type(exc).__name__}: {str(exc).splitlines()[0]}"}
    if not res.summary.feasible:
        return {"error": f"the planned walk is infeasible ({res.summary.n_infeasible} samples)"}
    try:
        rep = simulate_mujoco(
            robot,
            res.trajectory,
            cycles=int(params["sim_cycles"]),
            timestep=float(params["timestep"]),
            criteria=FallCriteria(height_error=float(params["height_error"]), tilt=TILT_MAX),
        )
    except QuadrupedDynError as exc:
        return {"error": f"not simulated: {type(exc).__name__}: {str(exc).splitlines()[0]}"}
    return {
        "survived_cycles": rep.survived_cycles,
        "fell": rep.fell,
        "fall_reason": rep.fall_reason,
        "progress": rep.progress,
        "planned_progress": rep.planned_progress,
        "drift_position_max": rep.drift.base_position_max,
        "drift_attitude_max": rep.drift.base_attitude_max,
        "slip_max": rep.slip_max,
        "slip_mean": rep.slip_mean,
        "liftoff": rep.liftoff,
        "pd_share": rep.pd_share,
        "saturation": rep.saturation,
        "joule_sim": rep.joule_sim,
        "joule_plan": rep.joule_plan,
    }


@dataclass(frozen=True)
class SimulatedWalk:
    """One simulated key walk (an item of ``simulation.walks``).

    Attributes:
        gait: The gait.
        kind: ``"max_speed"`` or ``"t_opt"`` (module docstring).
        period: T [s].
        stride: S [m].
        speed: :math:`V_G` [m/s].
        froude: :math:`V_G^2/(g l)` [-].
        walks: The verdict (None when nothing was simulated).
        failed: The checks it failed, in words (empty when it walks).
        figures: The simulation's figures (:func:`simulate_point`; empty when not simulated).
        joule_ratio: Simulated / planned Joule loss per cycle [-] (NaN when not simulated).
        reason: Why nothing was simulated, else None.
    """

    gait: str
    kind: str
    period: float
    stride: float
    speed: float
    froude: float
    walks: bool | None
    failed: tuple[str, ...]
    figures: dict[str, Any]
    joule_ratio: float
    reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """An item of ``simulation.walks`` in report.json."""
        out = {
            "gait": self.gait,
            "kind": self.kind,
            "period": self.period,
            "stride": self.stride,
            "speed": self.speed,
            "froude": self.froude,
            "walks": self.walks,
            "failed": list(self.failed),
            "figures": dict(self.figures),
            "joule_ratio": self.joule_ratio,
        }
        if self.reason is not None:
            out["reason"] = self.reason
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SimulatedWalk:
        """Inverse of :meth:`to_json` (null ratio as NaN)."""
        ratio = d["joule_ratio"]
        return cls(
            **{k: d[k] for k in ("gait", "kind", "period", "stride", "speed", "froude", "walks")},
            failed=tuple(d["failed"]),
            figures=dict(d["figures"]),
            joule_ratio=math.nan if ratio is None else float(ratio),
            reason=d.get("reason"),
        )


@dataclass(frozen=True)
class Simulation:
    """The simulated proof of the key walks (``"simulation"`` of report.json).

    Attributes:
        cycles: Periods simulated per walk.
        thresholds: The verdict's thresholds (:func:`thresholds`, SI units).
        walks: Per gait in report order, its maximum-speed walk then its T_opt walk.
        method: How the walks were chosen and simulated, in words.
    """

    cycles: int
    thresholds: dict[str, float]
    walks: tuple[SimulatedWalk, ...]
    method: str

    def to_json(self) -> dict[str, Any]:
        """The ``simulation`` object of report.json."""
        return json_safe(
            {
                "cycles": self.cycles,
                "thresholds": dict(self.thresholds),
                "walks": [w.to_json() for w in self.walks],
                "method": self.method,
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Simulation:
        """Inverse of :meth:`to_json`."""
        return cls(
            cycles=d["cycles"],
            thresholds=dict(d["thresholds"]),
            walks=tuple(SimulatedWalk.from_json(w) for w in d["walks"]),
            method=d["method"],
        )


@dataclass(frozen=True)
class _KeyWalk:
    gait: str
    kind: str
    period: float
    stride: float
    speed: float
    reason: str | None = None


def key_walks(report: Report) -> list[_KeyWalk]:
    """Per gait, the maximum-speed walk and the T_opt walk (module docstring), or why not."""
    out = []
    for g in report.settings.gaits:
        num = report.max_speed.numeric[g]
        ok = [i for i, S in enumerate(num.stride) if S > 0.0 and math.isfinite(num.P_at_max[i])]
        if ok:
            i = max(ok, key=lambda k: num.speed[k])
            out.append(_KeyWalk(g, "max_speed", num.periods[i], num.stride[i], num.speed[i]))
        else:
            out.append(_KeyWalk(g, "max_speed", *(math.nan,) * 3, "no feasible stride > 0"))
        best = [c for c in report.gait_selection if g in c.by_gait]
        if best:
            c = best[-1]  # gait_selection is in ascending speed
            T = c.by_gait[g].T
            alpha = report.energy[g].duty_factor
            out.append(_KeyWalk(g, "t_opt", T, c.speed * alpha * T, c.speed))
        else:
            out.append(_KeyWalk(g, "t_opt", *(math.nan,) * 3, "no stable, feasible grid walk"))
    return out


def _points(report: Report, walks: list[_KeyWalk], cycles: int) -> dict[int, dict[str, Any]]:
    """The simulation sweep's points, by index in ``walks`` (walks with a reason have none)."""
    from quadruped_dyn.analysis.report.points import report_walk

    s = report.settings
    height_error = thresholds(report.robot.leg_length)["height_error_max"]
    params: dict[int, dict[str, Any]] = {}
    for k, w in enumerate(walks):
        if w.reason is None:
            p = report_walk(s, w.gait, w.period, w.stride)
            p.update(
                task="simulate",
                sim_cycles=cycles,
                timestep=timestep(w.period, s.samples_per_cycle),
                height_error=height_error,
            )
            params[k] = p
    return params


def _simulated(w: _KeyWalk, r: dict[str, Any] | None, g: float, l_: float) -> SimulatedWalk:
    """A key walk with its simulation's figures and verdict (or why there are none)."""
    fr = w.speed**2 / (g * l_) if math.isfinite(w.speed) else math.nan
    head = (w.gait, w.kind, w.period, w.stride, w.speed, fr)
    reason = w.reason or (r or {}).get("error")
    if r is None or reason is not None:
        return SimulatedWalk(*head, None, (), {}, math.nan, reason or "not simulated")
    ok, failed = verdict(r, l_)
    return SimulatedWalk(*head, ok, failed, {name: r[name] for name in _FIGURES}, _ratio(r))


def run(
    report: Report,
    *,
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> Simulation:
    """Simulate the key walks of a report as a resumable sweep (``directory``).

    Args:
        report: The assembled report (its max-speed results and gait selection).
        directory: The sweep directory (a rerun resumes it).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from quadruped_dyn.analysis.report.points import report_point
    from quadruped_dyn.analysis.sweep import cached_robot, point_key, run_sweep

    robot = cached_robot(report.settings.robot)
    l_ = report.robot.leg_length
    cycles = CYCLES_QUICK if report.settings.preset == "quick" else CYCLES
    walks = key_walks(report)
    if robot.base != "paper":
        why = (
            f"not simulated: the MuJoCo model maps the 5-DoF 'paper' base (Collie-2's), this "
            f"robot's base is {robot.base!r}"
        )
        walks = [replace(w, reason=w.reason or why) for w in walks]
    params = _points(report, walks, cycles)
    results: dict[str, dict[str, Any]] = {}
    if params:
        res = run_sweep(
            report_point,
            list(params.values()),
            directory=directory,
            workers=workers,
            scheduler=scheduler,
            progress=progress,
            desc="simulation",
            check=_check,
        )
        results = dict(zip(res.keys, res.results, strict=True))
    g = -float(robot.model.gravity.linear[2])
    out = tuple(
        _simulated(w, results.get(point_key(params[k])) if k in params else None, g, l_)
        for k, w in enumerate(walks)
    )
    fewer = ", fewer than the full report's 5 to keep the quick preset fast"
    method = (
        f"MuJoCo contact simulation ({cycles} periods per walk{fewer if cycles != CYCLES else ''}"
        "), planned Joule-optimal torques plus the joint PD kp = 3 u_limit/rad, kd = 0.02 s kp, "
        "paper base; per gait the maximum-speed walk (full-dynamics bisection) and the T_opt walk "
        "(least P at the fastest speed with a stable, feasible walk)"
    )
    return Simulation(cycles, thresholds(l_), out, method)


def _check(params: dict[str, Any]) -> None:
    """run_sweep's check of a simulation point: its walk part is a valid walk point."""
    from quadruped_dyn.analysis.sweep import check_walk_params

    check_walk_params({**params, "task": "walk"})


def summary_lines(sim: Simulation | None, gaits: Sequence[str]) -> list[str]:
    """report.md's section on the simulated walks (a table and the thresholds)."""
    head = ["## Simulated proof of the key walks (MuJoCo)\n"]
    if sim is None:
        return [*head, "n/a: not simulated (a report.json written before the simulation).\n"]
    th = sim.thresholds
    lines = [
        *head,
        f"{sim.method}.\n",
        "A walk **walks** when it does not fall (base height within "
        f"{th['height_error_max']:.3f} m of the plan, roll and pitch within "
        f"{math.degrees(th['tilt_max']):.0f}°, no body part on the floor), makes at least "
        f"{100 * th['progress_min_fraction']:.0f} % of the planned progress, stays within "
        f"{th['drift_position_max']:.3f} m of the planned base position, no foot slips more than "
        f"{th['slip_max']:.3f} m in a stance, and its Joule loss per cycle is within a factor "
        f"{th['joule_ratio_max']:g} of the plan's.\n",
        "| gait | walk | T [s] | S [m] | V_G [m/s] | Fr | walks | cycles | progress / plan [m] "
        "| drift max [m] | slip max [m] | Joule sim/plan | failed |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    order = {g: i for i, g in enumerate(gaits)}
    for w in sorted(sim.walks, key=lambda w: order.get(w.gait, 99)):
        f = w.figures
        if w.walks is None:
            cells = ["n/a"] * 6 + [w.reason or ""]
        else:
            cells = [
                "**yes**" if w.walks else "**no**",
                f"{f['survived_cycles']}/{sim.cycles}",
                f"{f['progress']:.3f} / {f['planned_progress']:.3f}",
                f"{f['drift_position_max']:.4f}",
                f"{f['slip_max']:.4f}",
                f"{w.joule_ratio:.3f}",
                "; ".join(w.failed) or "—",
            ]
        nums = [f"{x:.3f}" if math.isfinite(x) else "—" for x in (w.period, w.stride, w.speed)]
        fr = f"{w.froude:.3g}" if math.isfinite(w.froude) else "—"
        lines.append(
            "| " + " | ".join([w.gait, w.kind.replace("_", " "), *nums, fr, *cells]) + " |"
        )
    return [*lines, ""]
