r"""Sensitivity of each conclusion to the assumed inputs (report.json ``sensitivity``).

For each assumed input over a stated plausible range (:func:`sensitivity_inputs`: total mass,
stance torque limit, :math:`\xi_{1limit}`, :math:`\mu`, sole size), whether each of the five
conclusions holds, and the values where it flips. The conclusions are evaluated on a reduced
problem (:mod:`.sensitivity_eval`) whose probe walks run as a resumable sweep in
``DIR/sensitivity`` (:func:`quadruped_dyn.analysis.sweep.run_sweep`: local workers or Dask); each
walk's feasibility threshold per input is computed once
(:mod:`quadruped_dyn.analysis.criteria.sensitivity`), so the verdict at any input value costs no
further walk: the verdicts are scanned over the range and every change bisected on the input
(:func:`.sensitivity_eval.flips`).

Presets: the quick report probes strides every ``stride_search_max / 15`` (Collie-2: 4 cm) up to 5
steps, scans 5 values per input and brackets the contact thresholds to 1/8 of their range; the
full report every ``stride_search_max / 20`` (3 cm) up to 7 steps, 9 values, 1/32. Strides beyond
the largest stable stride over the inputs' ranges are not probed.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from quadruped_dyn.analysis.criteria.sensitivity import MASS, MU, SOLE, STANCE
from quadruped_dyn.analysis.report._format import floats, fmt, json_safe
from quadruped_dyn.analysis.report.conclusions import CONCLUSIONS
from quadruped_dyn.analysis.report.sensitivity_eval import (
    XI,
    ProbeWalk,
    ReducedProblem,
    explain,
    flips,
    scan,
    stability_function,
)
from quadruped_dyn.analysis.report.settings import COLLIE2, PACE, TROT, ReportSettings
from quadruped_dyn.robot import Robot

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "INFLUENCE_GROUPS",
    "INFLUENCE_NOTE_MEASURED",
    "PROBED_GAITS",
    "METHOD",
    "InputSensitivity",
    "Sensitivity",
    "SensitivityInput",
    "compute_sensitivity",
    "quantified_influence",
    "sensitivity_inputs",
    "with_sensitivity",
]

PROBED_GAITS = (TROT, PACE)
"""The gaits of the reduced problem: those conclusions 2 to 5 compare (crawl is not probed)."""

INFLUENCE_NOTE_MEASURED = (
    "the conclusions each assumption can influence are a first qualitative mapping (where the "
    "value enters the computation); the influence texts of the mass, torque limit, stability "
    "input, friction and sole groups are measured by the sensitivity analysis (``sensitivity``: "
    "one input at a time over its plausible range, the conclusions on their reduced problem)"
)
"""report.json's ``assumptions_note`` when the sensitivity is computed."""

METHOD = (
    "each conclusion on its reduced problem (probe walks: trot and pace at the shortest, longest "
    "and V_Gmax periods over a stride grid, and at the middle speed over every period), each "
    "walk's feasibility threshold per input computed once (stance limits and mass: the sizing "
    "LP, exact; mu and sole: bisection of LP feasibility), P held at its nominal value; the "
    "verdicts scanned over each input's range with the others nominal, every change bisected"
)
"""How ``sensitivity`` is computed, in the words of report.json."""


@dataclass(frozen=True)
class SensitivityInput:
    """One assumed input and its plausible range.

    Attributes:
        name: Key (``mass_scale``, ``stance_torque_scale``, ``xi_limit_deg``, ``mu``,
            ``sole_scale``).
        unit: Unit of the values.
        nominal: The report's value.
        lo: Bottom of the range.
        hi: Top of the range.
        source: Why this range, in words.
        applied: How a value is applied, in words.
    """

    name: str
    unit: str
    nominal: float
    lo: float
    hi: float
    source: str
    applied: str

    def to_json(self) -> dict[str, Any]:
        """The input's fields (an item's ``input`` in ``sensitivity.inputs``)."""
        return {
            "name": self.name,
            "unit": self.unit,
            "nominal": self.nominal,
            "range": [self.lo, self.hi],
            "source": self.source,
            "applied": self.applied,
        }

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> SensitivityInput:
        """Inverse of :meth:`to_json`."""
        lo, hi = d["range"]
        rest = {k: v for k, v in d.items() if k != "range"}
        return cls(**rest, lo=lo, hi=hi)


def sensitivity_inputs(robot: Robot, settings: ReportSettings) -> tuple[SensitivityInput, ...]:
    r"""The inputs and their ranges (a robot with point feet has no sole input).

    Args:
        robot: The reported robot.
        settings: The report's settings (nominal μ and :math:`\xi_{1limit}`).
    """
    from quadruped_dyn.analysis.criteria.max_speed import swing_torque_limit

    U = swing_torque_limit(robot)
    if robot.name == COLLIE2:
        stance_source = (
            f"the paper's {U:g} N m is the limit of the actuator that swings a leg (sec. 5); a "
            "stance leg's actuators can hold more for a short time: the assumed hip pitch motor "
            "stalls at 24 V / 2 ohm x 0.026 N m/A x 12 = 3.7 N m, 3.3 times it"
        )
    else:
        stance_source = (
            f"the URDF effort ({U:g} N m at the hip pitch) is one rating of the actuators; a "
            "short-time peak of up to about 3 times a continuous rating is assumed, as for "
            "Collie-2's motors"
        )
    out = [
        SensitivityInput(
            MASS,
            "-",
            1.0,
            0.8,
            1.2,
            f"the model's {robot.mass:.4g} kg is the sum of assumed parts (the paper gives no "
            "mass); +-20 % spans a small electric quadruped of its size",
            "every link's mass and rotational inertia times the factor",
        ),
        SensitivityInput(
            STANCE,
            "-",
            1.0,
            0.5,
            3.0,
            stance_source,
            "the torque limits of every joint of the legs in stance at each sample times the "
            "factor, the swing legs' as they are",
        ),
        SensitivityInput(
            XI,
            "deg",
            float(settings.xi_limit_deg),
            5.0,
            15.0,
            "the paper's experimental 10° (sec. 4.3), +-50 %",
            "the pace limit angle of eq. 10 and the exact pendulum solution",
        ),
        SensitivityInput(
            MU,
            "-",
            float(settings.mu),
            0.3,
            1.0,
            "a rubber sole on a floor: 0.3 (smooth, dusty) to 1.0 (dry, rough); the paper gives "
            "none",
            "the friction coefficient of every stance foot",
        ),
    ]
    if robot.sole is not None:
        hx, hy = robot.sole
        out.append(
            SensitivityInput(
                SOLE,
                "-",
                1.0,
                0.5,
                1.5,
                f"the assumed sole {2000 * hx:.0f} x {2000 * hy:.0f} mm (the paper gives none), "
                "half to one and a half of it",
                "both sole half-lengths times the factor (centre-of-pressure bounds and the trot "
                "pendulum's tolerance)",
            )
        )
    return tuple(out)


@dataclass(frozen=True)
class InputSensitivity:
    """The five conclusions along one input (an item of ``sensitivity.inputs``).

    Attributes:
        input: The input and its range.
        values: The scanned values, ascending (the range's ends and the nominal value included).
        holds: Per value, the five reduced verdicts, shape (len(values), 5).
        flips: Per conclusion (5), the ``(value, holds_above)`` where its verdict changes.
    """

    input: SensitivityInput
    values: tuple[float, ...]
    holds: tuple[tuple[bool, ...], ...]
    flips: tuple[tuple[tuple[float, bool], ...], ...]

    def summary(self, conclusion: int) -> str:
        """One conclusion along this input, in words."""
        inp, i = self.input, conclusion - 1
        col = [h[i] for h in self.holds]
        fl = self.flips[i]
        rng = f"{inp.name} in [{inp.lo:g}, {inp.hi:g}]"
        if not fl:
            return f"{'holds' if col[0] else 'does not hold'} over {rng}"
        parts = [
            f"{'holds' if up else 'fails'} above {x:.4g}, {'fails' if up else 'holds'} below"
            for x, up in fl
        ]
        return f"flips on {rng}: " + "; ".join(parts)

    def to_json(self) -> dict[str, Any]:
        """An item of ``sensitivity.inputs``."""
        return json_safe(
            {
                "input": self.input.to_json(),
                "values": list(self.values),
                "holds": {str(i + 1): [h[i] for h in self.holds] for i in range(5)},
                "flips": {
                    str(i + 1): [{"value": x, "holds_above": up} for x, up in self.flips[i]]
                    for i in range(5)
                },
                "summary": {str(i + 1): self.summary(i + 1) for i in range(5)},
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> InputSensitivity:
        """Inverse of :meth:`to_json` (``summary`` is derived)."""
        cols = [d["holds"][str(i + 1)] for i in range(5)]
        return cls(
            input=SensitivityInput.from_json(d["input"]),
            values=floats(d["values"]),
            holds=tuple(tuple(bool(c[j]) for c in cols) for j in range(len(d["values"]))),
            flips=tuple(
                tuple((float(f["value"]), bool(f["holds_above"])) for f in d["flips"][str(i + 1)])
                for i in range(5)
            ),
        )


@dataclass(frozen=True)
class Sensitivity:
    """The ``sensitivity`` object of report.json (docs/report-json.md).

    Attributes:
        method: How it is computed (:data:`METHOD`).
        probes: The reduced problem's probe walks, in words and numbers.
        holds_nominal: The five reduced verdicts at the nominal inputs.
        inputs: One :class:`InputSensitivity` per input.
        mechanisms: Conclusion (``"2"``, ``"5"``) -> the reduced max-speed evidence at
            nominal and with the stance torque limits at the top of their range, in words, for
            those that fail at nominal.

    :meth:`conditions` gives, per conclusion, where (one input at a time) its reduced verdict is
    the opposite of the nominal one.
    """

    method: str
    probes: Mapping[str, Any]
    holds_nominal: tuple[bool, ...]
    inputs: tuple[InputSensitivity, ...]
    mechanisms: Mapping[str, str]

    def conditions(self, conclusion: int) -> str:
        """Where (one input at a time) the conclusion's reduced verdict differs from nominal."""
        i = conclusion - 1
        want = not self.holds_nominal[i]
        parts = []
        for s in self.inputs:
            where = [x for x, h in zip(s.values, s.holds, strict=True) if h[i] == want]
            if where:
                parts.append(s.summary(conclusion))
        verb = "would hold" if want else "would fail"
        if not parts:
            return f"{verb} for no single input within its range"
        return f"{verb}: " + "; ".join(parts)

    def to_json(self) -> dict[str, Any]:
        """The ``sensitivity`` object of report.json."""
        return json_safe(
            {
                "method": self.method,
                "probes": dict(self.probes),
                "holds_nominal": list(self.holds_nominal),
                "inputs": [s.to_json() for s in self.inputs],
                "conditions": {str(i + 1): self.conditions(i + 1) for i in range(5)},
                "mechanisms": dict(self.mechanisms),
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Sensitivity:
        """Inverse of :meth:`to_json` (``conditions`` are derived)."""
        return cls(
            method=d["method"],
            probes=dict(d["probes"]),
            holds_nominal=tuple(bool(x) for x in d["holds_nominal"]),
            inputs=tuple(InputSensitivity.from_json(s) for s in d["inputs"]),
            mechanisms=dict(d["mechanisms"]),
        )


@dataclass(frozen=True)
class _Preset:
    """Resolution of the reduced problem (module docstring)."""

    step_divisor: float
    steps: int
    n_scan: int
    contact_divisor: float
    flip_tol: float


_QUICK = _Preset(15.0, 5, 5, 8.0, 1e-2)
_FULL = _Preset(20.0, 7, 9, 32.0, 1e-3)


def _probe_points(
    robot: Robot,
    settings: ReportSettings,
    max_stride: Mapping[tuple[str, float], Mapping[str, Any]],
    preset: _Preset,
    inputs: tuple[SensitivityInput, ...],
) -> tuple[dict[str, Any], list[dict], dict[tuple[str, float, float], dict]]:
    """The reduced problem's layout and its sweep points (module docstring of the eval)."""
    from planners.gaits import make_gait
    from quadruped_dyn.analysis.criteria.sensitivity import threshold_params
    from quadruped_dyn.analysis.report.points import report_walk

    periods = tuple(sorted(float(T) for T in settings.periods))
    speeds = sorted(float(V) for V in settings.speeds)
    gaits = [g for g in PROBED_GAITS if g in settings.gaits]
    alpha = {g: make_gait(g).duty_factor for g in gaits}
    step = float(f"{settings.stride_search_max / preset.step_divisor:.4g}")
    grid = tuple(round(step * (k + 1), 12) for k in range(preset.steps))
    by = {i.name: i for i in inputs}
    stab_at = stability_function(robot, settings.xi_limit_deg, settings.trot_T_max_at_S0)
    corners = [(XI, by[XI].hi), (XI, settings.xi_limit_deg)]
    if SOLE in by:
        corners += [(SOLE, by[SOLE].lo), (SOLE, by[SOLE].hi)]
    layout: dict[str, Any] = {"gaits": gaits, "alpha": alpha, "step": step}
    layout["speed_periods"] = {}
    layout["strides"] = {}
    points: dict[tuple[str, float, float], dict] = {}
    sole = (by[SOLE].lo, by[SOLE].hi) if SOLE in by else (0.5, 1.5)  # point feet: not used
    ranges = {MU: (by[MU].lo, by[MU].hi), SOLE: sole}
    tol = {k: (hi - lo) / preset.contact_divisor for k, (lo, hi) in ranges.items()}

    def add(g: str, T: float, S: float) -> None:
        w = report_walk(settings, g, T, S)
        points[(g, T, S)] = threshold_params(w, ranges=ranges, tol=tol)

    for g in gaits:
        best = max(periods, key=lambda T: max_stride[(g, T)]["speed"])
        sp = tuple(sorted({periods[0], best, periods[-1]}))
        layout["speed_periods"][g] = sp
        for T in sp:
            cap = max(stab_at(n, x).max_stable_stride(g, T) for n, x in corners)
            strides = tuple(S for S in grid if S <= cap + step)
            layout["strides"][(g, T)] = strides
            for S in strides:
                add(g, T, S)
        for T in periods:
            add(g, T, speeds[len(speeds) // 2] * alpha[g] * T)
    layout["energy_speed"] = speeds[len(speeds) // 2]
    layout["energy_periods"] = periods
    layout["stab_at"] = stab_at
    return layout, list(points.values()), points


def compute_sensitivity(
    robot: Robot,
    settings: ReportSettings,
    max_stride: Mapping[tuple[str, float], Mapping[str, Any]],
    *,
    directory: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> Sensitivity:
    """Run (or resume) the probe sweep in ``directory`` and scan every input (module doc).

    Args:
        robot: The reported robot (nominal).
        settings: The report's settings (the quick preset gives the coarse version).
        max_stride: The report sweep's max-stride results, (gait, period) -> result (the probe
            period of each gait's V_Gmax).
        directory: The sweep directory (a rerun resumes it).
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None for local processes.
        progress: Show a progress bar.
    """
    from quadruped_dyn.analysis.criteria.sensitivity import threshold_point
    from quadruped_dyn.analysis.sweep import point_key, run_sweep

    preset = _QUICK if settings.preset == "quick" else _FULL
    inputs = sensitivity_inputs(robot, settings)
    layout, pts, by_walk = _probe_points(robot, settings, max_stride, preset, inputs)
    res = run_sweep(
        threshold_point,
        pts,
        directory=directory,
        workers=workers,
        scheduler=scheduler,
        progress=progress,
        desc="sensitivity",
    )
    results = dict(zip(res.keys, res.results, strict=True))
    walks = {}
    for (g, T, S), p in by_walk.items():
        r = results[point_key(p)]
        thresholds = {k: float(v) for k, v in r["thresholds"].items()}
        walks[(g, T, S)] = ProbeWalk(g, T, S, bool(r["feasible"]), float(r["P"]), thresholds)
    rp = ReducedProblem(
        robot=robot,
        duty_factors=layout["alpha"],
        speed_periods=layout["speed_periods"],
        strides=layout["strides"],
        stride_step=layout["step"],
        resolution=settings.stride_tol,
        energy_speed=layout["energy_speed"],
        energy_periods=layout["energy_periods"],
        walks=walks,
        stability_at=layout["stab_at"],
    )
    nominal = rp.verdicts(STANCE, 1.0)
    out = []
    for inp in inputs:
        grid = np.linspace(inp.lo, inp.hi, preset.n_scan)
        values = sorted({*(round(float(x), 10) for x in grid), inp.nominal})
        holds = scan(rp, inp.name, values)
        tol = preset.flip_tol * (inp.hi - inp.lo)
        fl = tuple(tuple(flips(rp, inp.name, values, c, tol)) for c in range(1, 6))
        out.append(InputSensitivity(inp, tuple(values), tuple(holds), fl))
    probes = _probes_json(rp, layout, max_stride, directory)
    top = next(i.hi for i in inputs if i.name == STANCE)
    mechanisms = {
        str(c): f"{explain(rp, STANCE, 1.0)}. {explain(rp, STANCE, top)}"
        for c in (2, 5)
        if not nominal[c - 1]
    }
    return Sensitivity(METHOD, probes, nominal, tuple(out), mechanisms)


def _probes_json(
    rp: ReducedProblem,
    layout: Mapping[str, Any],
    max_stride: Mapping[tuple[str, float], Mapping[str, Any]],
    directory: Path,
) -> dict[str, Any]:
    """``sensitivity.probes``: the layout, and the nominal strides beside the bisection's."""
    return {
        "gaits": layout["gaits"],
        "speed_periods": {g: list(v) for g, v in layout["speed_periods"].items()},
        "stride_step": layout["step"],
        "strides": {f"{g} {T:g}": list(v) for (g, T), v in layout["strides"].items()},
        "energy_speed": layout["energy_speed"],
        "energy_periods": list(layout["energy_periods"]),
        "walks": len(rp.walks),
        "directory": directory.name,
        "nominal_check": [
            {
                "gait": g,
                "period": T,
                "reduced_stride": d.stride[k],
                "bisection": [max_stride[(g, T)]["stride"], max_stride[(g, T)]["upper"]],
            }
            for g in layout["gaits"]
            for d in [rp.max_speed(g, STANCE, 1.0)]
            for k, T in enumerate(d.periods)
        ],
    }


INFLUENCE_GROUPS: dict[str, str] = {
    "mass": MASS,
    "shape": MASS,
    "torque_limit": STANCE,
    "stability_input": XI,
    "friction": MU,
    "sole": SOLE,
}
"""Influence group of the assumptions ledger -> the sensitivity input that measures it."""


def quantified_influence(texts: Mapping[str, str], sens: Sensitivity) -> dict[str, str]:
    """The ledger's influence texts, those of the measured groups replaced by the sensitivity.

    Args:
        texts: Influence group -> qualitative text (:func:`.assumptions.influence_texts`).
        sens: The sensitivity.
    """
    by = {s.input.name: s for s in sens.inputs}
    out = dict(texts)
    for group, name in INFLUENCE_GROUPS.items():
        if group in out and name in by:
            s = by[name]
            verdicts = "; ".join(f"({c}) {s.summary(c)}" for c in range(1, 6))
            out[group] = f"sensitivity ({name}, the others nominal): {verdicts}"
    return out


def markdown_section(sens: Sensitivity, full: tuple[bool, ...]) -> list[str]:
    """The report.md section: per conclusion and input, whether it holds and where it flips.

    Args:
        sens: The sensitivity.
        full: The full model's five verdicts (the report's ``conclusions``).
    """
    out = [
        "## Sensitivity of the conclusions",
        "",
        f"Method: {sens.method}. Probes: {sens.probes.get('walks')} walks "
        f"(stride step {fmt(sens.probes.get('stride_step'))} m, cached in "
        f"`{sens.probes.get('directory')}/`).",
        "",
        "| input | unit | nominal | range | source |",
        "|---|---|---|---|---|",
    ]
    for s in sens.inputs:
        i = s.input
        out.append(f"| `{i.name}` | {i.unit} | {i.nominal:g} | {i.lo:g} – {i.hi:g} | {i.source} |")
    out += [
        "",
        "| conclusion | full model | reduced, nominal | "
        + " | ".join(f"`{s.input.name}`" for s in sens.inputs)
        + " |",
        "|---" * (3 + len(sens.inputs)) + "|",
    ]
    for c in range(1, 6):
        cells = [s.summary(c) for s in sens.inputs]
        out.append(
            f"| ({c}) | {'holds' if full[c - 1] else 'fails'} | "
            f"{'holds' if sens.holds_nominal[c - 1] else 'fails'} | " + " | ".join(cells) + " |"
        )
    out.append("")
    for c in range(1, 6):
        if not full[c - 1] or not sens.holds_nominal[c - 1]:
            how = sens.mechanisms.get(str(c))
            out.append(
                f"- ({c}) {CONCLUSIONS[c - 1]} It {sens.conditions(c)}."
                + (f" Mechanism (reduced problem): {how}." if how else "")
            )
    return [*out, ""]


def with_sensitivity(
    report: Any,
    robot: Robot,
    settings: ReportSettings,
    max_stride: Mapping[tuple[str, float], Mapping[str, Any]],
    out: Path,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> Any:
    """The report with its ``sensitivity`` (sweep ``out/sensitivity``) and measured influences.

    The ledger's influence texts of the measured groups (:func:`quantified_influence`) are
    replaced; the report is returned unchanged without trot or pace.

    Args:
        report: The assembled :class:`~.model.Report`.
        robot: The reported robot.
        settings: The report's settings.
        max_stride: The report sweep's max-stride results.
        out: The report directory.
        workers: Local worker processes (None: one per core).
        scheduler: Dask scheduler address, or None.
        progress: Show a progress bar.
    """
    from dataclasses import replace

    if not set(settings.gaits) & set(PROBED_GAITS):
        return report
    sens = compute_sensitivity(
        robot,
        settings,
        max_stride,
        directory=out / "sensitivity",
        workers=workers,
        scheduler=scheduler,
        progress=progress,
    )
    return replace(
        report,
        sensitivity=sens,
        assumptions_note=INFLUENCE_NOTE_MEASURED,
        assumptions_influence=quantified_influence(report.assumptions_influence, sens),
    )


def plot_sensitivity(sens: Sensitivity) -> Figure:
    """The figure: per input, where along its range each conclusion holds (green) or not (red).

    One panel per input; one row per conclusion; the scanned values as dots, the flips as black
    ticks, the nominal value as a dashed line. A layout fixed in inches
    (:func:`quadruped_dyn.plots.grid_figure`); a panel's bars and ticks are one line collection
    each.

    Args:
        sens: The sensitivity.

    Returns:
        The figure (not saved).
    """
    from matplotlib.collections import LineCollection

    from quadruped_dyn.plots import Margins, grid_figure, panel_title

    n = len(sens.inputs)
    fig, axes = grid_figure(
        (7.0, 1.3 + 1.15 * n),
        n,
        1,
        Margins(left=0.45, right=0.35, top=0.35, bottom=0.6, hspace=0.6),
        sharex=False,
    )
    for ax, s in zip(axes[:, 0], sens.inputs, strict=True):
        inp = s.input
        bars: list[list[tuple[float, float]]] = []
        colors: list[str] = []
        ticks: list[list[tuple[float, float]]] = []
        for c in range(5):
            y = 5 - c
            pts = sorted([(x, h[c]) for x, h in zip(s.values, s.holds, strict=True)])
            edges = [inp.lo, *(x for x, _ in s.flips[c]), inp.hi]
            holds0 = pts[0][1]
            for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
                holds = holds0 if k % 2 == 0 else not holds0
                bars.append([(a, y), (b, y)])
                colors.append("tab:green" if holds else "tab:red")
            ticks += [[(x, y - 0.35), (x, y + 0.35)] for x, _ in s.flips[c]]
        ax.add_collection(LineCollection(bars, colors=colors, linewidths=6, capstyle="butt"))
        ax.add_collection(LineCollection(ticks, colors="black", linewidths=1.2))
        xs = [x for x in s.values for _ in range(5)]
        ax.plot(xs, [5 - c for _ in s.values for c in range(5)], "k.", ms=3)
        ax.axvline(inp.nominal, color="0.3", ls="--", lw=0.8)
        ax.set_yticks(range(1, 6), [f"({5 - k})" for k in range(5)])
        ax.set_xlim(inp.lo, inp.hi)
        ax.set_ylim(0.4, 5.6)
        ax.set_xlabel(f"{inp.name} [{inp.unit}]" if inp.unit != "-" else inp.name)
    panel_title(
        axes[0, 0],
        "conclusions along each input (green: holds, red: does not; dashed: nominal)",
        fontsize=9,
    )
    return fig
