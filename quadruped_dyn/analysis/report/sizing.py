r"""Actuator sizing of the report's key walks, and the torque the paper's :math:`V_{Gmax}` needs.

Two resumable sweeps (:mod:`quadruped_dyn.analysis.sweep`) in ``DIR/sizing``:

* **key walks** (:func:`key_walks`): per gait, its **maximum-speed walk** (the period and largest
  stride of its full-dynamics :math:`V_{Gmax}`, sec. 5) and its **T_opt walk** (at the fastest
  speed of the energy grid where the gait has a stable, feasible walk, the grid's period of least
  P, sec. 6 and 8.3.3). Each is planned and solved as in the report's sweep and sized by
  :func:`quadruped_dyn.sizing.size_actuators`: per joint group (one per position of the leg chain,
  ``"all joints"``, and the hip pitch with the other joints unlimited, ``"hip pitch alone"``) the
  smallest uniform scale of its torque limits that makes every sample feasible (docs/sizing.md);
* **the torque for a target speed** (:func:`~quadruped_dyn.analysis.criteria.speed_torque.
  torque_for_speed`): per gait of duty factor 0.5, the actuators a walk at eq. (17)'s
  :math:`V_{Gmax}` needs, over the report's periods that are stable at that speed: the best
  period's all-joints scale and hip pitch torque (the other joints unlimited) beside eq. (12)'s
  :math:`48JS/(lT^2)`.

The results are ``sizing`` in report.json (:class:`ActuatorSizing`) and a table in report.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from quadruped_dyn.analysis.report._format import fmt, json_safe, nan_if_null
from quadruped_dyn.analysis.report.model import Report
from quadruped_dyn.analysis.report.settings import PACE, TROT
from quadruped_dyn.sizing import HIP_PITCH_ALONE

__all__ = [
    "DIRECTORY",
    "MAX_SPEED_WALK",
    "T_OPT_WALK",
    "ActuatorSizing",
    "KeyWalk",
    "compute_sizing",
    "key_walks",
    "markdown_section",
    "sizing_point",
    "speed_torque_point",
]

DIRECTORY = "sizing"
"""The sizing sweeps' directory, under the report directory."""

MAX_SPEED_WALK = "max speed"
T_OPT_WALK = "T_opt"


@dataclass(frozen=True)
class KeyWalk:
    """A walk of the sizing table.

    Attributes:
        gait: Its gait.
        kind: :data:`MAX_SPEED_WALK` or :data:`T_OPT_WALK`.
        period: T [s].
        stride: S [m].
        speed: Its speed :math:`V_G` [m/s].
    """

    gait: str
    kind: str
    period: float
    stride: float
    speed: float


def key_walks(report: Report) -> tuple[KeyWalk, ...]:
    """Per gait its maximum-speed walk and its T_opt walk (module docstring).

    A gait without a positive stride at its :math:`V_{Gmax}`, or without a stable, feasible walk
    on the energy grid, has no such walk.
    """
    out = []
    for g, d in report.max_speed.numeric.items():
        i = d.best
        if d.stride[i] > 0:
            out.append(KeyWalk(g, MAX_SPEED_WALK, d.periods[i], d.stride[i], d.speed[i]))
        alpha = report.energy[g].duty_factor
        for choice in sorted(report.gait_selection, key=lambda c: -c.speed):
            best = choice.by_gait.get(g)
            if best is not None:
                V = choice.speed
                out.append(KeyWalk(g, T_OPT_WALK, best.T, V * alpha * best.T, V))
                break
    return tuple(out)


def sizing_point(params: dict[str, Any]) -> dict[str, Any]:
    """Sweep point function: plan and solve a walk (:func:`~..sweep.walk_params`) and size it.

    Args:
        params: A walk point with ``task = "sizing"``.

    Returns:
        ``feasible`` (the walk with the robot's limits), ``n_samples`` and ``groups``: per group
        its ``scale``, ``needed`` [N·m], ``limit`` [N·m], ``joint``, ``t`` [s] of the binding
        sample, ``finite_scale`` and ``reason``; ``failure`` when the walk cannot be planned.
    """
    from quadruped_dyn.analysis.sweep import evaluate_walk, point_robot
    from quadruped_dyn.exceptions import QuadrupedDynError
    from quadruped_dyn.sizing import size_actuators

    robot = point_robot(params)
    try:
        walk = evaluate_walk({**params, "task": "walk"})
    except QuadrupedDynError as exc:
        return {"feasible": False, "failure": f"{type(exc).__name__}: {exc}".splitlines()[0]}
    sized = size_actuators(robot, walk, prune=True)  # exact for the walk's scale
    return json_safe(
        {
            "feasible": bool(walk.summary.feasible),
            "n_samples": sized.n_samples,
            "groups": {
                g.name: {
                    "scale": g.scale,
                    "needed": g.needed,
                    "limit": g.limit,
                    "joint": g.joint,
                    "t": g.t,
                    "finite_scale": g.finite_scale,
                    "reason": g.reason,
                }
                for g in sized.groups
            },
        }
    )


def speed_torque_point(params: dict[str, Any]) -> dict[str, Any]:
    """Sweep point function: :func:`~quadruped_dyn.analysis.criteria.speed_torque.torque_for_speed`.

    Args:
        params: ``{"task": "speed_torque", "engine", "robot", "gait", "speed", "periods",
            "samples_per_cycle", "mu", "xi_limit_deg", "trot_T_max_at_S0"}``.

    Returns:
        ``best`` (``period``, ``stride``, ``scale``, ``hip_pitch``, ``analytic``; None when no
        period can be sized), ``hip_pitch_limit`` [N·m] and ``points`` (per period the same keys
        with ``stable`` and ``note``).
    """
    from quadruped_dyn.analysis.criteria.speed_torque import torque_for_speed
    from quadruped_dyn.analysis.sweep import cached_robot

    res = torque_for_speed(
        cached_robot(params["robot"]),
        params["gait"],
        params["speed"],
        periods=params["periods"],
        samples_per_cycle=params["samples_per_cycle"],
        mu=params["mu"],
        xi_limit=math.radians(params["xi_limit_deg"]),
        trot_T_max_at_S0=params["trot_T_max_at_S0"],
    )

    def row(p: Any) -> dict[str, Any]:
        return {
            "period": p.period,
            "stride": p.stride,
            "stable": p.stable,
            "scale": p.scale,
            "hip_pitch": p.hip_pitch,
            "analytic": p.analytic,
            "note": p.note,
        }

    return json_safe(
        {
            "hip_pitch_limit": res.hip_pitch_limit,
            "best": row(res.best) if res.best is not None else None,
            "points": [row(p) for p in res.points],
        }
    )


@dataclass(frozen=True)
class ActuatorSizing:
    """The ``sizing`` object of report.json.

    Attributes:
        walks: Per key walk (:func:`key_walks`): the walk and :func:`sizing_point`'s result.
        target_speed: Eq. (17)'s :math:`V_{Gmax}` [m/s], the target of ``speed_torque``.
        speed_torque: Gait -> :func:`speed_torque_point`'s result.
        groups: The group names, in table order.
    """

    walks: tuple[tuple[KeyWalk, dict[str, Any]], ...]
    target_speed: float
    speed_torque: dict[str, dict[str, Any]]
    groups: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """The ``sizing`` object."""
        return json_safe(
            {
                "groups": list(self.groups),
                "walks": [
                    {
                        "gait": w.gait,
                        "kind": w.kind,
                        "period": w.period,
                        "stride": w.stride,
                        "speed": w.speed,
                        **r,
                    }
                    for w, r in self.walks
                ],
                "target_speed": self.target_speed,
                "target_source": "eq. 17: U_limit l T_max / (24 J)",
                "speed_torque": self.speed_torque,
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> ActuatorSizing:
        """Inverse of :meth:`to_json`."""
        keys = ("gait", "kind", "period", "stride", "speed")
        walks = tuple(
            (KeyWalk(*(w[k] for k in keys)), {k: v for k, v in w.items() if k not in keys})
            for w in d["walks"]
        )
        target = nan_if_null(d["target_speed"])
        return cls(walks, target, dict(d["speed_torque"]), tuple(d["groups"]))


SPEED_TORQUE_SAMPLES = 20
"""Samples per cycle of the walks of the torque for eq. 17's speed (``torque_for_speed``'s)."""


def _speed_point(report: Report, gait: str, engine: str) -> dict[str, Any]:
    """The :func:`speed_torque_point` of a gait at eq. 17's V_Gmax over the report's periods."""
    s = report.settings
    return {
        "task": "speed_torque",
        "engine": engine,
        "robot": s.robot,
        "gait": gait,
        "speed": float(report.max_speed.V_Gmax),
        "periods": [float(T) for T in sorted(s.periods)],
        "samples_per_cycle": SPEED_TORQUE_SAMPLES,
        "mu": s.mu,
        "xi_limit_deg": s.xi_limit_deg,
        "trot_T_max_at_S0": s.trot_T_max_at_S0,
    }


def compute_sizing(
    out: Path,
    report: Report,
    *,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> ActuatorSizing:
    """Run the sizing sweeps into ``out/sizing`` (module docstring).

    Args:
        out: The report directory (existing).
        report: The computed report (its maximum speeds and gait selection give the key walks).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from quadruped_dyn.analysis.report.points import report_point, report_walk
    from quadruped_dyn.analysis.sweep import (
        cached_robot,
        engine_fingerprint,
        point_key,
        run_sweep,
    )
    from quadruped_dyn.sizing import default_groups

    s = report.settings
    walks = key_walks(report)
    walk_points = [{**report_walk(s, w.gait, w.period, w.stride), "task": "sizing"} for w in walks]
    target = report.max_speed.V_Gmax
    gaits = [g for g in (TROT, PACE) if g in s.gaits]
    speed_points = [_speed_point(report, g, engine_fingerprint()) for g in gaits]
    points = [*walk_points, *speed_points] if math.isfinite(target) else walk_points
    res = run_sweep(
        report_point,
        points,
        directory=out / DIRECTORY,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="sizing",
    )
    by_key = dict(zip(res.keys, res.results, strict=True))
    groups = tuple(g.name for g in default_groups(cached_robot(s.robot)))
    return ActuatorSizing(
        walks=tuple((w, by_key[point_key(p)]) for w, p in zip(walks, walk_points, strict=True)),
        target_speed=float(target),
        speed_torque={
            g: by_key[point_key(p)]
            for g, p in zip(gaits, speed_points, strict=True)
            if math.isfinite(target)
        },
        groups=groups,
    )


# ---- report.md -----------------------------------------------------------------------------------


def _scale(group: dict[str, Any] | None) -> str:
    """A table cell: the group's scale, ``∞`` when no scale makes every sample feasible."""
    if group is None:
        return "—"
    x = group.get("scale")
    return "∞" if x is None else fmt(float(x), 3)


def markdown_section(report: Report) -> list[str]:
    """The section of report.md: the sizing table of the key walks, the torque for eq. 17."""
    sz = report.sizing
    if sz is None:
        return []
    out = [
        "## Actuator sizing of the key walks\n",
        "Per walk and joint group, the smallest uniform factor of the group's torque limits with "
        "which every sample has torques within eq. 3, the contact conditions and the limits "
        "(< 1: the actuators are stronger than the walk needs; ∞: no factor does; "
        "docs/sizing.md). `hip pitch alone`: the other joints unlimited, with the hip pitch "
        "torque it needs [N·m]. Max-speed walk: the period and largest stride of the gait's "
        "full-dynamics V_Gmax; T_opt walk: at the fastest grid speed where the gait has a stable, "
        "feasible walk, its period of least P.\n",
        "| gait | walk | T [s] | S [m] | V_G [m/s] | "
        + " | ".join(sz.groups)
        + " | hip pitch alone [N·m] |",
        "|---|---|---|---|---|" + "---|" * (len(sz.groups) + 1),
    ]
    for w, r in sz.walks:
        groups = r.get("groups", {})
        hp = groups.get(HIP_PITCH_ALONE, {}).get("needed")
        cells = " | ".join(_scale(groups.get(g)) for g in sz.groups)
        if not groups:
            cells = " | ".join("—" for _ in sz.groups) + f" (not planned: {r.get('failure', '')})"
        out.append(
            f"| {w.gait} | {w.kind} | {w.period:g} | {w.stride:.4f} | {w.speed:.3f} | {cells} | "
            f"{'∞' if hp is None and groups else fmt(hp, 4)} |"
        )
    out.append("")
    if sz.speed_torque:
        out += [
            f"**The torque eq. 17's V_Gmax = {sz.target_speed:.3f} m/s needs**, per gait and "
            "period of the report's grid (S = V_G α T; planned with "
            f"{SPEED_TORQUE_SAMPLES} samples per cycle; `all joints`: the smallest scale of every "
            "limit, ∞ where none makes every sample feasible; `hip pitch alone`: the other "
            "joints unlimited):\n",
            "| gait | T [s] | S [m] | stable | all joints scale | hip pitch alone [N·m] | "
            "eq. 12, 48 J S/(l T²) [N·m] | note |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for g, r in sz.speed_torque.items():
            for p in r["points"]:
                stable = {True: "yes", False: "no", None: "—"}[p["stable"]]
                planned = p["stable"] is True and not p["note"]
                scale = _scale(p) if planned else "—"
                hp = p["hip_pitch"]
                hp_text = ("∞" if hp is None else fmt(hp, 4)) if planned else "—"
                out.append(
                    f"| {g} | {p['period']:g} | {p['stride']:.4f} | {stable} | {scale} | "
                    f"{hp_text} | {fmt(p['analytic'], 4)} | {p['note']} |"
                )
        limit = next(iter(sz.speed_torque.values()))["hip_pitch_limit"]
        best = {g: r["best"] for g, r in sz.speed_torque.items()}
        found = ", ".join(
            f"{g}: all limits x{fmt(b['scale'], 4)} at T = {b['period']:g} s, hip pitch "
            f"{fmt(b['hip_pitch'], 4)} N·m"
            for g, b in best.items()
            if b is not None
        )
        out.append(
            f"\nHip pitch limit {fmt(limit, 4)} N·m. "
            + (f"Best: {found}." if found else "No stable period of the grid can be sized: ")
            + (
                ""
                if found
                else "eq. 17's speed is not reachable by scaling the actuators, at any stable "
                "period the contact conditions (or the leg's reach) fail whatever the torques, or "
                "the period is unstable at the stride the speed needs."
            )
            + "\n"
        )
    return out
