r"""The five conclusions on a reduced problem, as functions of one assumed input.

Each conclusion is decided on the smallest computation that decides it in the report
(:mod:`.conclusions`), on **probe walks** whose feasibility at any value of the inputs is known
from their thresholds (:mod:`quadruped_dyn.analysis.criteria.sensitivity`):

1. the stability models alone (:func:`.conclusions` rule, the robot's pendulums at the input);
2. per gait (trot, pace), the largest feasible and stable stride at each **probe period** (the
   shortest and longest period of the report and the period of the report's :math:`V_{Gmax}`):
   between the first probe stride infeasible at the input and the one below it, the stride where
   the walks' threshold reaches the input value, interpolated linearly (where the input does not
   decide the upper probe, the nominal crossing of the stance torque threshold; capped by the
   stable stride); trended by the report's own rule and resolution (its bisection tolerance);
3. those same speeds: the largest is before the longest period;
4. per gait, P at the **probe speed** (the middle speed of the report's grid) over every period
   of the report, feasible at the input: an interior minimum in T;
5. the same walks: trot's P below pace's at most periods where both are feasible and stable, and
   pace's largest probe speed above trot's by more than its resolution.

The P of a probe walk is its nominal Joule optimum: exact wherever that optimum stays feasible at
the input value; the mass scale multiplies every P by :math:`k^2`, which changes no comparison.
A walk infeasible at the nominal input has no P: it is not added to the energy comparisons when an
input relaxes (the energy verdicts are then on the nominal points that stay feasible).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np

from quadruped_dyn.analysis.criteria.sensitivity import MASS, MU, SOLE, STANCE
from quadruped_dyn.analysis.criteria.stability import GaitStability
from quadruped_dyn.analysis.report.max_speed import NumericMaxSpeed
from quadruped_dyn.analysis.report.settings import PACE, TROT
from quadruped_dyn.robot import Robot

__all__ = ["XI", "ProbeWalk", "ReducedProblem", "explain", "flips", "scan"]

XI = "xi_limit_deg"
"""The pace limit angle input [deg] (stability only: no walk threshold)."""


@dataclass(frozen=True)
class ProbeWalk:
    """One probe walk and its thresholds (a point of the sensitivity sweep).

    Attributes:
        gait: Gait name.
        period: T [s].
        stride: S [m].
        feasible: Feasible at the nominal inputs.
        P: Nominal P [J/m] (NaN unless feasible).
        thresholds: Input -> threshold (:func:`~quadruped_dyn.analysis.criteria.sensitivity.
            walk_thresholds`).
    """

    gait: str
    period: float
    stride: float
    feasible: bool
    P: float
    thresholds: dict[str, float]

    def feasible_at(self, name: str, x: float) -> bool:
        """Feasible with input ``name`` at ``x`` (the others nominal)."""
        t = self.thresholds.get(name)
        if t is None:  # an input without a walk threshold (xi1limit)
            return self.feasible
        return x <= t if name == MASS else x >= t


@dataclass(frozen=True, eq=False)
class ReducedProblem:
    r"""The probe walks and the stability models of the reduced conclusions.

    Attributes:
        robot: The robot at the nominal inputs.
        duty_factors: Gait -> :math:`\alpha` [-].
        speed_periods: Gait -> the probe periods of conclusions 2, 3, 5 [s], ascending.
        strides: Gait, period -> the probe strides [m], ascending (empty: unstable everywhere).
        stride_step: The probe stride step [m].
        resolution: The stride resolution of the trend and speed rules [m] (the report's
            bisection tolerance, as the full judge uses).
        energy_speed: The probe speed of conclusions 4, 5 [m/s].
        energy_periods: The report's periods [s], ascending.
        walks: (gait, period, stride) -> probe walk.
        stability_at: (input, value) -> the stability models there.
    """

    robot: Robot
    duty_factors: dict[str, float]
    speed_periods: dict[str, tuple[float, ...]]
    strides: dict[tuple[str, float], tuple[float, ...]]
    stride_step: float
    resolution: float
    energy_speed: float
    energy_periods: tuple[float, ...]
    walks: dict[tuple[str, float, float], ProbeWalk]
    stability_at: Callable[[str, float], GaitStability]
    _cache: dict[tuple[str, float], tuple[Any, ...]] = field(default_factory=dict)

    @property
    def gaits(self) -> tuple[str, ...]:
        """The probed gaits (trot, pace: those of the report)."""
        return tuple(self.speed_periods)

    def energy_stride(self, gait: str, T: float) -> float:
        r"""The probe speed's stride at a period, :math:`S = V_G\alpha T` [m]."""
        return self.energy_speed * self.duty_factors[gait] * T

    def max_speed(self, gait: str, name: str, x: float) -> NumericMaxSpeed:
        """The largest feasible and stable probe stride per probe period at the input."""
        stab = self.stability_at(name, x)
        periods = self.speed_periods[gait]
        rows = [self._max_stride(gait, T, stab, name, x) for T in periods]
        alpha = self.duty_factors[gait]
        return NumericMaxSpeed(
            periods=periods,
            stride=tuple(r[0] for r in rows),
            speed=tuple(r[0] / (alpha * T) for r, T in zip(rows, periods, strict=True)),
            P_at_max=(math.nan,) * len(periods),
            limited_by=tuple(r[1] for r in rows),
            failure=("",) * len(periods),
            eq15_speed=tuple(self._eq15(T) for T in periods),
        )

    def _eq15(self, T: float) -> float:
        """Eq. (15)'s speed limit of the nominal robot at period T [m/s] (the trend's text)."""
        from planners.swing import speed_limit_torque
        from quadruped_dyn.analysis.criteria.max_speed import robot_speed_parameters

        key = ("eq15", T)
        if key not in self._cache:
            p = robot_speed_parameters(self.robot)
            self._cache[key] = (float(speed_limit_torque(p.U_limit, p.J, p.l, T)),)
        return float(self._cache[key][0])

    def _max_stride(
        self, gait: str, T: float, stab: GaitStability, name: str, x: float
    ) -> tuple[float, str]:
        """(largest feasible and stable stride [m], what limits it), between the probes.

        The first probe stride that is infeasible at ``x`` or beyond the stable stride ends the
        search; in the interval below it, the stride where the walk's threshold reaches ``x`` is
        interpolated linearly in the threshold between the two probes (:func:`_crossing`).
        """
        cap = stab.max_stable_stride(gait, T)
        if cap < 0.0:
            return 0.0, "unstable"
        prev: ProbeWalk | None = None
        for S in self.strides[(gait, T)]:
            w = self.walks[(gait, T, S)]
            ok = w.feasible_at(name, x)
            if S > cap:
                edge = _crossing(prev, w, name, x) if not ok else math.inf
                return (edge, "dynamics") if edge < cap else (cap, "stability")
            if not ok:
                return (_crossing(prev, w, name, x) if prev is not None else 0.0), "dynamics"
            prev = w
        return (prev.stride if prev is not None else 0.0), "bracket"

    def energy_row(self, gait: str, name: str, x: float) -> tuple[np.ndarray, np.ndarray]:
        """(P [J/m], stable) at the probe speed per report period; P NaN where infeasible."""
        stab = self.stability_at(name, x)
        P, stable = [], []
        for T in self.energy_periods:
            w = self.walks[(gait, T, self.energy_stride(gait, T))]
            P.append(w.P if w.feasible and w.feasible_at(name, x) else math.nan)
            stable.append(stab.is_stable(gait, T, w.stride))
        return np.array(P), np.array(stable, dtype=bool)

    def verdicts(self, name: str, x: float) -> tuple[bool, ...]:
        """The five reduced conclusions at input ``name`` = ``x`` (cached)."""
        key = (name, float(x))
        if key not in self._cache:
            self._cache[key] = _verdicts(self, name, float(x))
        return tuple(bool(v) for v in self._cache[key])


def _crossing(lo: ProbeWalk | None, hi: ProbeWalk, name: str, x: float) -> float:
    """The stride [m] between a feasible probe ``lo`` and an infeasible ``hi`` at input ``x``.

    Linear in the input's threshold between the two probes. Where that threshold does not
    decide ``hi`` (not finite: ``hi`` fails at every value of the range for another reason;
    an input without walk thresholds, :data:`XI`), the nominal crossing: linear in the stance
    torque threshold at 1. ``lo``'s stride when neither is defined; 0 without ``lo``.
    """
    if lo is None:
        return 0.0
    own = _interpolated(lo, hi, name, x)
    if own is None and lo.feasible:
        own = _interpolated(lo, hi, STANCE, 1.0)
    return lo.stride if own is None else own


def _interpolated(lo: ProbeWalk, hi: ProbeWalk, name: str, x: float) -> float | None:
    """Stride where the threshold of ``name``, linear between the probes, is ``x`` (or None)."""
    a, b = lo.thresholds.get(name), hi.thresholds.get(name)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
        return None
    if b <= 0 or a == b:  # mass: 0 means infeasible at every scale
        return None
    theta = min(max((x - a) / (b - a), 0.0), 1.0)
    return lo.stride + theta * (hi.stride - lo.stride)


def _verdicts(rp: ReducedProblem, name: str, x: float) -> tuple[bool, ...]:
    """The five verdicts (module docstring)."""
    from quadruped_dyn.analysis.criteria.energy_fit import t_opt_grid
    from quadruped_dyn.analysis.report.conclusions import _shorter_period_is_stabler, _stride_trend

    c1 = _shorter_period_is_stabler(rp.stability_at(name, x)).holds
    speeds = {g: rp.max_speed(g, name, x) for g in rp.gaits}
    trends = [
        _stride_trend(g, d, rp.resolution, rp.duty_factors[g]).increasing for g, d in speeds.items()
    ]
    judged = [t for t in trends if t is not None]
    c2 = bool(judged) and all(judged)
    c3 = bool(speeds) and all(
        d.speed[d.best] > d.speed[-1] and d.speed[d.best] > 0 for d in speeds.values()
    )
    rows = {g: rp.energy_row(g, name, x) for g in rp.gaits}
    c4 = bool(rows)
    for P, _ in rows.values():
        ok = np.isfinite(P)
        _, interior = t_opt_grid(np.array(rp.energy_periods), P)
        c4 = c4 and int(ok.sum()) >= 3 and interior
    c5 = False
    if TROT in rows and PACE in rows:
        (Pt, st), (Pp, sp) = rows[TROT], rows[PACE]
        both = st & sp & np.isfinite(Pt) & np.isfinite(Pp)
        wins, total = int((Pt[both] < Pp[both]).sum()), int(both.sum())
        dt = speeds[TROT]
        res = rp.resolution / (rp.duty_factors[TROT] * dt.T_at_V_Gmax)
        c5 = total > 0 and 2 * wins > total and speeds[PACE].V_Gmax - dt.V_Gmax > res
    return (bool(c1), bool(c2), bool(c3), bool(c4), bool(c5))


def explain(rp: ReducedProblem, name: str, x: float) -> str:
    """The reduced max-speed evidence at input ``name`` = ``x``, in words (conclusions 2, 5).

    Per probed gait, the trend of the largest stride (the report's words) and, at the probe
    period of its largest speed, the first probe stride beyond it with the stance torque scale
    it needs (``inf``: no torque scale makes it feasible, a contact condition binds).
    """
    from quadruped_dyn.analysis.report.conclusions import _stride_trend

    parts = []
    for g in rp.gaits:
        d = rp.max_speed(g, name, x)
        text = _stride_trend(g, d, rp.resolution, rp.duty_factors[g]).text
        T = d.T_at_V_Gmax
        beyond = [S for S in rp.strides[(g, T)] if S > d.V_Gmax * rp.duty_factors[g] * T + 1e-12]
        if beyond:
            need = rp.walks[(g, T, beyond[0])].thresholds.get(STANCE, math.nan)
            text += (
                f"; at T = {T:g} s the probe S = {100 * beyond[0]:.1f} cm needs stance torque "
                f"scale {need:.3g}"
                + (
                    " (none does: a contact condition binds, so the largest stride is known to "
                    f"one probe step, {100 * rp.stride_step:.0f} cm)"
                    if math.isinf(need)
                    else ""
                )
            )
        parts.append(text)
    return f"at {name} = {x:g}: " + "; ".join(parts)


def scan(rp: ReducedProblem, name: str, values: Sequence[float]) -> list[tuple[bool, ...]]:
    """The five verdicts at each value of input ``name``."""
    return [rp.verdicts(name, float(x)) for x in values]


def flips(
    rp: ReducedProblem, name: str, values: Sequence[float], conclusion: int, tol: float
) -> list[tuple[float, bool]]:
    """Where a conclusion's verdict changes along the sorted ``values``, bisected to ``tol``.

    Args:
        rp: The reduced problem.
        name: The input.
        values: Its scanned values, ascending.
        conclusion: 1 to 5.
        tol: Bracket width of the bisection, in the input's unit.

    Returns:
        ``(value, holds_above)`` per change: the middle of the final bracket, and the verdict
        just above it.
    """
    out = []
    i = conclusion - 1
    for a, b in zip(values[:-1], values[1:], strict=True):
        va, vb = rp.verdicts(name, a)[i], rp.verdicts(name, b)[i]
        if va == vb:
            continue
        lo, hi = float(a), float(b)
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if rp.verdicts(name, mid)[i] == va:
                lo = mid
            else:
                hi = mid
        out.append((0.5 * (lo + hi), bool(vb)))
    return out


def stability_function(
    robot: Robot, xi_limit_deg: float, trot_T_max_at_S0: float
) -> Callable[[str, float], GaitStability]:
    """(input, value) -> the robot's stability models there (cached; others nominal)."""
    from quadruped_dyn.analysis.criteria.sensitivity import mass_scaled_robot, sole_scaled_robot
    from quadruped_dyn.analysis.criteria.stability import gait_stability

    def models(r: Robot, xi: float) -> GaitStability:
        return gait_stability(r, xi_limit=math.radians(xi), trot_T_max_at_S0=trot_T_max_at_S0)

    nominal = models(robot, xi_limit_deg)

    @lru_cache(maxsize=256)
    def at(name: str, x: float) -> GaitStability:
        if name == XI:
            return models(robot, x)
        if name == MASS:
            return models(mass_scaled_robot(robot, x), xi_limit_deg)
        if name == SOLE:
            return models(sole_scaled_robot(robot, x), xi_limit_deg)
        if name in (STANCE, MU):
            return nominal
        raise KeyError(name)

    return at
