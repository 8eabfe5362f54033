r"""Judge step of the report: the five conclusions of the abstract, from the typed results.

Each conclusion is a function of the computed :class:`~.model.Report` (and the stability models
of sec. 4) returning a :class:`~.model.Conclusion`: whether it holds for this model, and the
computed numbers it rests on, in words.

1. *The shorter a period, the more stable the walk*: the pace roll amplitude of the exact
   solution of eq. (8) and the trot diagonal pendulum's end-of-support angle grow with T.
2. *A longer period and a wider stride increase the maximum speed*: over the periods where the
   dynamics (not stability) limit the stride, the largest stride and its speed grow with T by
   more than the bisection's resolution :math:`tol/(\alpha T)` (eq. 15 predicts a linear law).
3. *A period maximizes the speed*: trot's and pace's :math:`V_{Gmax}` peak before the longest
   period.
4. *A period minimizes the energy at a given speed*: P has an interior minimum in T at at least
   half of the speeds with three or more feasible periods, for trot and for pace.
5. *Trot for energy, pace for maximum speed*: trot has the lower P at most points where both
   are feasible and stable, and pace's :math:`V_{Gmax}` exceeds trot's by more than the
   bisection's resolution.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from quadruped_dyn.analysis.criteria.stability import GaitStability
from quadruped_dyn.analysis.report._format import fmt, speed_key
from quadruped_dyn.analysis.report.max_speed import NumericMaxSpeed
from quadruped_dyn.analysis.report.model import Conclusion, Report
from quadruped_dyn.analysis.report.settings import CRAWL, PACE, TROT

__all__ = ["CONCLUSIONS", "judge"]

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

_UNREACHABLE = re.compile(r"^(\w+): leg (\w+) cannot reach .*?: ([^:]+)$")


def judge(
    report: Report, stability: GaitStability, hip_pitch_joints: Sequence[str]
) -> tuple[Conclusion, ...]:
    """The five conclusions, in the abstract's order.

    Args:
        report: The computed report (its conclusions are not read).
        stability: The robot's stability models (sec. 4).
        hip_pitch_joints: The robot's hip pitch joints (names in failure descriptions).
    """
    return (
        _shorter_period_is_stabler(stability),
        _longer_period_is_faster(report),
        _a_period_maximizes_speed(report),
        _a_period_minimizes_energy(report),
        _trot_for_energy_pace_for_speed(report, hip_pitch_joints),
    )


def _conclusion(id_: int, holds: bool, evidence: str) -> Conclusion:
    """Conclusion ``id_`` with the abstract's statement."""
    return Conclusion(id=id_, statement=CONCLUSIONS[id_ - 1], holds=holds, evidence=evidence)


def _monotone(values: Iterable[float], tol: float = 0.0) -> bool:
    """At least two values, none falling by more than ``tol``."""
    v = np.asarray(list(values), dtype=float)
    return bool(v.size >= 2 and np.all(np.diff(v) > -tol))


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


def _resolution(report: Report, gait: str) -> float:
    r"""Bisection bracket of the gait's :math:`V_{Gmax}` [m/s]: :math:`tol/(\alpha T)`."""
    d = report.max_speed.numeric.get(gait)
    if d is None:
        return math.nan
    return report.settings.stride_tol / (report.energy[gait].duty_factor * d.T_at_V_Gmax)


# ---- (1) stability decreases with the period -----------------------------------------------------


def _shorter_period_is_stabler(stab: GaitStability) -> Conclusion:
    """Conclusion 1 from the exact pace solution of eq. (8) and the trot diagonal pendulum."""
    Tg = np.linspace(0.2, 1.2, 11)
    xi_exact = stab.pace.xi1_max(Tg)
    pace_text = (
        f"pace: the steady roll amplitude xi1max grows with T "
        f"({math.degrees(xi_exact[0]):.2f}° at {Tg[0]:.1f} s to "
        f"{math.degrees(xi_exact[-1]):.2f}° at {Tg[-1]:.1f} s, exact solution of eq. 8), "
        f"so T <= T_max = {stab.pace.T_max_eq10:.3f} s (eq. 10); "
    )
    if stab.trot is None:
        holds = bool(np.all(np.diff(xi_exact) > 0))
        trot_text = (
            "trot: not assessed, the diagonal pendulum is not defined for point feet (no soles); "
            f"trot is capped at the pace T_max ({stab.trot_rule}), so the verdict rests on pace."
        )
        return _conclusion(1, holds, pace_text + trot_text)
    trot_angle = [stab.trot.pendulum.final_angle(T, 0.0) for T in Tg]
    holds = bool(np.all(np.diff(xi_exact) > 0) and np.all(np.diff(trot_angle) > 0))
    trot_text = (
        "trot: the diagonal pendulum's end-of-support angle grows as cosh(sqrt(a) T/2) "
        f"({math.degrees(trot_angle[0]):.2f}° to {math.degrees(trot_angle[-1]):.2f}°) and "
        f"T_max falls with the stride ({stab.trot.T_max(0.0):.3f} s at S = 0, "
        f"{stab.trot.T_max(0.06):.3f} s at 6 cm)."
    )
    return _conclusion(1, holds, pace_text + trot_text)


# ---- (2) longer period and wider stride increase the maximum speed -------------------------------


@dataclass(frozen=True)
class _StrideTrend:
    """The largest stride and its speed over the dynamics-limited periods of one gait.

    Attributes:
        idx: Indices of the periods limited by the dynamics at a stride > 0.
        increasing: Stride and speed grow, beyond the bisection's resolution.
        stride_grows: The stride alone grows by more than the bisection tolerance.
        text: The evidence, in words.
    """

    idx: tuple[int, ...]
    increasing: bool | None
    stride_grows: bool
    text: str


def _stride_trend(gait: str, d: NumericMaxSpeed, tol: float, alpha: float) -> _StrideTrend:
    r"""The trend of one gait; ``increasing`` is None with fewer than two such periods.

    Each speed is known to :math:`tol/(\alpha T)` (the bisection's bracket): speeds must not fall
    by more than two neighbours' brackets, and the gain must exceed the first one's.
    """
    idx = tuple(i for i, lim in enumerate(d.limited_by) if lim == "dynamics" and d.stride[i] > 0)
    if len(idx) < 2:
        return _StrideTrend(
            idx, None, False, f"{gait}: fewer than two torque-limited periods, no trend"
        )
    strides = [d.stride[i] for i in idx]
    mono_s = _monotone(strides, tol)
    v = np.array([d.speed[i] for i in idx])
    err = np.array([tol / (alpha * d.periods[i]) for i in idx])
    mono_v = bool(np.all(np.diff(v) > -(err[:-1] + err[1:])))
    gain_ok = bool(v[-1] - v[0] > err[0])  # more than the first speed's possible underestimate
    increasing = mono_s and mono_v and gain_ok
    i0, i1 = idx[0], idx[-1]
    gain = d.speed[i1] / d.speed[i0] if d.speed[i0] > 0 else math.nan
    gain15 = d.eq15_speed[i1] / d.eq15_speed[i0]
    trend = "increasing" if increasing else "not increasing beyond the bisection resolution"
    text = (
        f"{gait}: over the torque/contact-limited periods "
        f"{', '.join(f'{d.periods[i]:g}' for i in idx)} s the largest stride is "
        f"{', '.join(f'{100 * d.stride[i]:.1f}' for i in idx)} cm and V_Gmax "
        f"{', '.join(f'{d.speed[i]:.3f}' for i in idx)} m/s ({trend}; "
        f"x{gain:.2f} from {d.periods[i0]:g} to {d.periods[i1]:g} s, eq. 15: x{gain15:.2f})"
    )
    stride_grows = mono_s and strides[-1] - strides[0] > tol
    return _StrideTrend(idx, increasing, stride_grows, text)


def _longer_period_is_faster(report: Report) -> Conclusion:
    """Conclusion 2 from the full-dynamics bisections, with the failing conditions if not."""
    num = report.max_speed.numeric
    tol = report.settings.stride_tol
    trends = {g: _stride_trend(g, d, tol, report.energy[g].duty_factor) for g, d in num.items()}
    judged = [t.increasing for t in trends.values() if t.increasing is not None]
    parts = [t.text for t in trends.values()]
    for g, t in trends.items():
        if t.increasing is not False:
            continue
        conds = sorted({_condition(num[g].failure[i]) for i in t.idx})
        trend = (
            "the largest stride grows with T but not as fast as T, so the speed S/(alpha T) "
            "stays flat"
            if t.stride_grows
            else "the largest stride does not grow with T beyond the bisection resolution, so "
            "the speed S/(alpha T) falls"
        )
        parts.append(
            f"Does not hold for {g}: {trend}; the failing conditions at the stride limit are "
            f"{', '.join(conds)} (eq. 13's T^2 law counts the swing inertia alone)"
        )
    evidence = "; ".join(parts) + ". Eq. 15 predicts V_G <= U l T/(24 J), linear in T."
    return _conclusion(2, bool(judged) and all(judged), evidence)


# ---- (3) a period maximizes the speed ------------------------------------------------------------


def _a_period_maximizes_speed(report: Report) -> Conclusion:
    """Conclusion 3 from trot's and pace's bisections, with eq. (14)-(18)'s type a or b."""
    ms = report.max_speed
    parts, ok = [], []
    for g in (TROT, PACE):
        d = ms.numeric.get(g)
        if d is None:
            continue
        i = d.best
        ok.append(d.speed[i] > d.speed[-1] and d.speed[i] > 0)
        after = d.limited_by[i + 1] if i + 1 < len(d.periods) else "end of grid"
        parts.append(
            f"{g}: V_Gmax = {d.speed[i]:.3f} m/s at T = {d.periods[i]:g} s, "
            f"{d.speed[-1]:.3f} m/s at the longest period {d.periods[-1]:g} s "
            f"(beyond the maximum: {after})"
        )
    lengths = f"S_max = {ms.S_max:.3f} m vs 2l = {ms.S_limit:.3f} m"
    if ms.type == "a":
        typed = (
            f"type a ({lengths}), so the speed-maximizing period is T_max (point A), not "
            f"eq. 18's {ms.T_speed_opt:.3f} s"
        )
    else:
        typed = (
            f"type b ({lengths}), so the stride limit 2l binds and eq. 18's period "
            f"{ms.T_speed_opt:.3f} s maximizes the speed (point B) when it is below T_max"
        )
    if report.stability.trot.defined:
        trot_end = (
            "the trot pendulum makes the stable stride shrink with T, so trot's maximum is where "
            f"the torque and stability limits cross (T = {ms.analytic.trot_T:.3f} s analytically)."
        )
    else:
        trot_end = (
            "trot is capped at the pace T_max (point feet), its analytic maximum is at "
            f"T = {ms.analytic.trot_T:.3f} s."
        )
    evidence = "; ".join(parts) + f". Analytic: {typed}; {trot_end}"
    return _conclusion(3, bool(ok) and all(ok), evidence)


# ---- (4) a period minimizes the energy for a given speed -----------------------------------------


def _a_period_minimizes_energy(report: Report) -> Conclusion:
    """Conclusion 4 from the grid minima of P in T (trot and pace judged, crawl reported)."""
    parts, ok = [], []
    for g in (TROT, PACE, CRAWL):
        e = report.energy.get(g)
        if e is None:
            continue
        rows = [o for o in e.T_opt_grid if o.n_periods >= 3]
        interior = [o for o in rows if o.interior]
        if g in (TROT, PACE):
            ok.append(bool(rows) and len(interior) * 2 >= len(rows))
        model = ", ".join(
            f"{speed_key(V)}: {fmt(x, 3)}" for V, x in zip(e.grid.speeds, e.T_opt, strict=True)
        )
        parts.append(
            f"{g}: interior grid minimum of P in T at {len(interior)}/{len(rows)} speeds with >= 3 "
            f"feasible periods; T_opt of the fit [m/s: s] {model}"
        )
    return _conclusion(4, bool(ok) and all(ok), "; ".join(parts) + ".")


# ---- (5) trot for energy, pace for maximum speed -------------------------------------------------


def _trot_cheaper(report: Report) -> tuple[int, int]:
    """(points where trot's P is below pace's, points where both are feasible and stable)."""
    t, p = report.energy.get(TROT), report.energy.get(PACE)
    if t is None or p is None:
        return 0, 0
    Pt, Pp = t.grid.P, p.grid.P
    both = (t.grid.stable & t.grid.feasible) & (p.grid.stable & p.grid.feasible)
    both &= np.isfinite(Pt) & np.isfinite(Pp)
    return int((Pt[both] < Pp[both]).sum()), int(both.sum())


def _speed_limits(report: Report, gaits: Iterable[str]) -> set[str]:
    """Failing conditions (without their margins) at the V_Gmax period of each gait."""
    out = set()
    for g in gaits:
        d = report.max_speed.numeric.get(g)
        if d is None:
            continue
        i = d.best
        if d.limited_by[i] == "dynamics" and d.failure[i]:
            out.add(_condition(d.failure[i]))
    return out


def _trot_for_energy_pace_for_speed(report: Report, hip_pitch_joints: Sequence[str]) -> Conclusion:
    """Conclusion 5 from the energy grids, the bisections and the gait selection."""
    wins, total = _trot_cheaper(report)
    by_gait = report.max_speed.by_gait
    vt, vp = by_gait.get(TROT, math.nan), by_gait.get(PACE, math.nan)
    res_v = _resolution(report, TROT)  # the bisection under-estimates by at most this
    energy_ok = total > 0 and wins * 2 > total
    speed_ok = vp - vt > res_v
    why = []
    if not energy_ok:
        why.append("trot is not the cheaper of trot and pace")
    if not speed_ok:
        held = _speed_limits(report, (TROT, PACE))
        hip_pitch = {f"torque_limit {j}" for j in hip_pitch_joints}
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
    an = report.max_speed.analytic
    sel = [s.gait for s in report.gait_selection]
    evidence = (
        f"energy: trot has the lower P at {wins}/{total} (speed, period) points where "
        f"both trot and pace are feasible and stable; speed: full-dynamics V_Gmax pace "
        f"{vp:.3f} m/s, trot {vt:.3f} m/s (trot's resolution {res_v:.4f} m/s); eq. 15 "
        f"capped by stability: pace {an.pace:.3f} m/s, trot {an.trot:.3f} m/s. "
        "Gait of least P per speed (stable, within limits): "
        + ", ".join(f"{s.speed:g} m/s: {s.gait}" for s in report.gait_selection)
        + ("" if all(sel) else " (None: no gait stable and within limits)")
        + (
            "; the static crawl is the cheapest at the speeds where it is chosen, unlike "
            "sec. 8.3.1 (the statement itself compares trot and pace)"
            if CRAWL in sel
            else ""
        )
        + "."
        + (f" Does not hold: {'; '.join(why)}." if why else "")
    )
    return _conclusion(5, bool(energy_ok and speed_ok), evidence)


def explain_failures(report: Report) -> tuple[Conclusion, ...]:
    """The conclusions, each that does not hold with its mechanism and when it would hold.

    The mechanism is the paper mode's attribution where the mode's verdict differs (which
    idealisation carries the conclusion, ``conclusions_paper_assumptions[*].carried_by``) and
    the sensitivity's account of the binding condition (``sensitivity.mechanisms``); the
    conditions are the sensitivity's flips over the assumed inputs (``sensitivity.conditions``)
    and whether it holds under the paper's idealisations. The sensitivity's part is used only
    where its reduced problem gives the judge's verdict at the nominal inputs
    (``sensitivity.holds_nominal``); otherwise the text says its flips do not apply. A
    conclusion that holds is unchanged;
    without the paper mode and the sensitivity (a report file from before them) nothing is added.

    Args:
        report: The judged report (``conclusions`` set; ``paper_mode`` judged).
    """
    from dataclasses import replace

    sens = report.sensitivity.to_json() if report.sensitivity is not None else {}
    mode = (
        {c.conclusion.id: c.to_json() for c in report.paper_mode.conclusions}
        if report.paper_mode is not None
        else {}
    )
    out = []
    for c in report.conclusions:
        key = str(c.id)
        pm = mode.get(c.id)
        nominal = sens.get("holds_nominal", [])
        agrees = len(nominal) >= c.id and bool(nominal[c.id - 1]) == c.holds
        why: list[str] = []
        when: list[str] = []
        if agrees and key in sens.get("mechanisms", {}):
            why.append(f"in the full model: {sens['mechanisms'][key]}")
        if agrees and key in sens.get("conditions", {}):
            when.append(f"sensitivity: {sens['conditions'][key]}")
        elif sens and not agrees:  # its flips would be those of the other verdict
            when.append(
                "sensitivity: not known from it (its reduced problem, a few probe periods per "
                "gait, gives the other verdict at the nominal inputs, so its flips do not apply)"
            )
        if pm is not None and pm.get("holds") and pm.get("carried_by"):
            why.insert(0, f"the idealisation that carries it in the paper: {pm['carried_by']}")
            when.append("it holds under the paper's idealisations (conclusions_paper_assumptions)")
        if c.holds or not (why or when):
            out.append(c)
            continue
        out.append(
            replace(
                c,
                mechanism="; ".join(why) or None,
                would_hold_if="; ".join(when) or None,
            )
        )
    return tuple(out)
