r"""The typed report: one frozen dataclass per object of report.json (docs/report-json.md).

:class:`Report` is what :func:`quadruped_dyn.analysis.report.build_report` returns;
:meth:`Report.to_json` gives report.json's content (its keys, their order and values) and
:meth:`Report.from_json` reads it back, so that ``Report.from_json(d).to_json() == d``.

JSON has no NaN nor infinity: a float that is NaN or infinite (an infeasible grid point, no
minimum of the fitted P in T) is written ``null`` and read back as NaN. Values that are *not
defined* for a robot (the trot diagonal pendulum of a point-foot robot, the exact pace
:math:`T_{max}` beyond the saddle) are ``None`` in the dataclasses, ``null`` in the file, and come
with a ``reason``. Symbols are the paper's: :math:`T` period [s], :math:`S` stride [m],
:math:`V_G` speed [m/s], :math:`P` energy per distance (eq. 22) [J/m], :math:`E_e` Joule loss per
cycle (eq. 21) [J], :math:`E_m` positive mechanical work per cycle (eq. 20) [J].

The results of the paper's sections have their own modules: :mod:`.stability` (sec. 4),
:mod:`.max_speed` (sec. 5), :mod:`.energy` (sec. 6-7); the report, its robot and inputs, the gait
selection (sec. 8.3.3), the paper-versus-engine rows, the conclusions and the comparison across
robots are here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from quadruped_dyn.analysis.report._format import json_safe, nan_if_null
from quadruped_dyn.analysis.report.energy import GaitEnergy
from quadruped_dyn.analysis.report.max_speed import MaxSpeed
from quadruped_dyn.analysis.report.settings import COLLIE2, ReportSettings
from quadruped_dyn.analysis.report.simulation import Simulation
from quadruped_dyn.analysis.report.stability import PaceResult, Stability, TrotResult
from quadruped_dyn.analysis.report.t_opt import TOptExplanation
from quadruped_dyn.exceptions import InvalidInput

if TYPE_CHECKING:  # they import this module
    from quadruped_dyn.analysis.report.paper_mode import PaperMode
    from quadruped_dyn.analysis.report.sensitivity import Sensitivity
    from quadruped_dyn.analysis.report.sizing import ActuatorSizing

__all__ = [
    "Assumption",
    "BestPeriod",
    "Comparison",
    "Conclusion",
    "GaitChoice",
    "GridScaling",
    "Inputs",
    "PaperRow",
    "Report",
    "RobotSummary",
    "RunFacts",
]


@dataclass(frozen=True)
class RobotSummary:
    """The robot's parameters of sec. 5, from Pinocchio (``"robot"``).

    Attributes:
        name: Registry name.
        leg_length: l, hip pitch axis to sole (or foot) [m].
        swing_inertia: J, swing-leg inertia about the hip pitch axis [kg m²].
        torque_limit: U_limit, hip pitch effort [N·m].
        mass: Total mass [kg].
    """

    name: str
    leg_length: float
    swing_inertia: float
    torque_limit: float
    mass: float

    def to_json(self) -> dict[str, Any]:
        """The ``robot`` object of report.json."""
        return json_safe(
            {
                "name": self.name,
                "leg_length": self.leg_length,
                "swing_inertia": self.swing_inertia,
                "torque_limit": self.torque_limit,
                "mass": self.mass,
            }
        )


@dataclass(frozen=True)
class Inputs:
    r"""The paper's experimental values used as inputs (``"inputs"``).

    Attributes:
        xi_limit_deg: Pace limit angle :math:`\xi_{1limit}` [deg] (sec. 4.3).
        trot_T_max_at_S0: Trot :math:`T_{max}` at S = 0 [s] (sec. 4.2), None when not used
            (point feet).
        note: Whether they are the paper's values for its robot or assumed for another.
        trot_T_max_at_S0_reason: Why ``trot_T_max_at_S0`` is None.
    """

    xi_limit_deg: float
    trot_T_max_at_S0: float | None
    note: str
    trot_T_max_at_S0_reason: str | None = None

    def to_json(self) -> dict[str, Any]:
        """The ``inputs`` object of report.json."""
        out: dict[str, Any] = {
            "xi_limit_deg": self.xi_limit_deg,
            "trot_T_max_at_S0": self.trot_T_max_at_S0,
            "note": self.note,
        }
        if self.trot_T_max_at_S0_reason is not None:
            out["trot_T_max_at_S0_reason"] = self.trot_T_max_at_S0_reason
        return json_safe(out)


@dataclass(frozen=True)
class Assumption:
    """One value the report uses that is not in the paper (an item of ``"assumptions"``).

    Built by :func:`quadruped_dyn.analysis.report.assumptions.assumptions`.

    Attributes:
        name: What it is: a dotted key of ``urdf/collie2_params.toml``
            (``"joints.knee_pitch.effort"``), ``"robot.total_mass"``, ``"settings.<field>"``,
            ``"posture.<field>"``, or the registry's ``"torque_limits.<joint>"``,
            ``"motors.<joint>.<attr>"``, ``"feet"``.
        value: Its value in ``unit``: a number, a tuple of numbers, or a word.
        unit: Its unit (``"-"`` for none).
        source: Where it comes from (``"assumed: <reason>"``, ``"calibrated: <target>"``).
        kind: ``"assumed"``, ``"calibrated"``, ``"default"`` (a documented default),
            ``"setting"`` (of the report) or ``"input"`` (the paper's Collie-2 value, assumed
            for another robot).
        conclusions: The conclusions (1-5) it can influence: a first qualitative mapping, not
            the sensitivity analysis (not yet computed).
        influence: Its influence group, a key of the report's ``assumptions_influence``
            (how, in words; :data:`~.assumptions.INFLUENCES`).
    """

    name: str
    value: float | tuple[float, ...] | str
    unit: str
    source: str
    kind: str
    conclusions: tuple[int, ...]
    influence: str

    def to_json(self) -> dict[str, Any]:
        """An item of the ``assumptions`` list of report.json."""
        return json_safe(
            {
                "name": self.name,
                "value": list(self.value) if isinstance(self.value, tuple) else self.value,
                "unit": self.unit,
                "source": self.source,
                "kind": self.kind,
                "conclusions": list(self.conclusions),
                "influence": self.influence,
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Assumption:
        """Inverse of :meth:`to_json`."""
        value = d["value"]
        return cls(
            **{
                **d,
                "value": tuple(value) if isinstance(value, list) else value,
                "conclusions": tuple(d["conclusions"]),
            }
        )


@dataclass(frozen=True)
class BestPeriod:
    """The stable, feasible period of least P of one gait at one speed.

    Attributes:
        P: Its energy per distance [J/m].
        T: The period [s].
    """

    P: float
    T: float


@dataclass(frozen=True)
class GaitChoice:
    """The gait selection of sec. 8.3.3 at one speed (an item of ``"gait_selection"``).

    Attributes:
        speed: :math:`V_G` [m/s].
        gait: The gait of least P among the stable, feasible walks, None if there is none.
        by_gait: Each gait's best period at this speed (gaits without one are absent).
    """

    speed: float
    gait: str | None
    by_gait: Mapping[str, BestPeriod]

    def to_json(self) -> dict[str, Any]:
        """An item of the ``gait_selection`` list of report.json."""
        return json_safe(
            {
                "speed": self.speed,
                "gait": self.gait,
                "by_gait": {g: {"P": b.P, "T": b.T} for g, b in self.by_gait.items()},
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> GaitChoice:
        """Inverse of :meth:`to_json`."""
        by_gait = {g: BestPeriod(**b) for g, b in d["by_gait"].items()}
        return cls(speed=d["speed"], gait=d["gait"], by_gait=by_gait)


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper-versus-engine table (an item of ``"paper_comparison"``).

    Attributes:
        quantity: What is compared, with its unit and section.
        paper: The paper's stated value (a number, or ``"a"``/``"b"`` for the type).
        engine: The engine's value.
        rel_diff: (engine - paper) / paper; 0 or NaN for strings.
        note: Where the engine's value comes from.
    """

    quantity: str
    paper: float | str
    engine: float | str | None
    rel_diff: float
    note: str

    def to_json(self) -> dict[str, Any]:
        """An item of the ``paper_comparison`` list of report.json."""
        return json_safe(
            {
                "quantity": self.quantity,
                "paper": self.paper,
                "engine": self.engine,
                "rel_diff": self.rel_diff,
                "note": self.note,
            }
        )

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> PaperRow:
        """Inverse of :meth:`to_json`."""
        return cls(**{**d, "rel_diff": nan_if_null(d["rel_diff"])})


@dataclass(frozen=True)
class GridScaling:
    """How the presets' grid was scaled to the robot (``"grid_scaling"``, settings module).

    Attributes:
        reference_leg_length: Collie-2's l_ref [m].
        leg_length: The robot's l [m].
        rule: The scaling rule, in words.
    """

    reference_leg_length: float
    leg_length: float
    rule: str

    @property
    def ratio(self) -> float:
        """The ratio l / l_ref [-]."""
        return self.leg_length / self.reference_leg_length

    def to_json(self) -> dict[str, Any]:
        """The ``grid_scaling`` object of report.json."""
        return json_safe(
            {
                "reference_leg_length": self.reference_leg_length,
                "leg_length": self.leg_length,
                "ratio": self.ratio,
                "rule": self.rule,
            }
        )


@dataclass(frozen=True)
class Conclusion:
    """One of the five conclusions of the abstract, judged (an item of ``"conclusions"``).

    Attributes:
        id: 1 to 5, the abstract's order.
        statement: The paper's sentence.
        holds: Whether it holds for this model.
        evidence: The computed numbers it rests on, in words.
        mechanism: Only where it does not hold: what makes it fail, in words (from the paper
            mode's attribution and the sensitivity; None otherwise or before they exist).
        would_hold_if: Only where it does not hold: the conditions under which it would hold
            (the sensitivity's flips, the paper mode's verdict), in words.
    """

    id: int
    statement: str
    holds: bool
    evidence: str
    mechanism: str | None = None
    would_hold_if: str | None = None

    def to_json(self) -> dict[str, Any]:
        """An item of the ``conclusions`` list of report.json (explanations only when set)."""
        out: dict[str, Any] = {
            "id": self.id,
            "statement": self.statement,
            "holds": self.holds,
            "evidence": self.evidence,
        }
        if self.mechanism is not None:
            out["mechanism"] = self.mechanism
        if self.would_hold_if is not None:
            out["would_hold_if"] = self.would_hold_if
        return out


@dataclass(frozen=True)
class Comparison:
    """The cross-robot comparison table (``"comparison"``).

    Attributes:
        robots: Registry names, in table order.
        quick: Whether the quick recipe was used.
        froude: Froude number of the energy trots [-].
        rows: One :func:`~quadruped_dyn.analysis.criteria.compare.robot_criteria` row per robot,
            as that function returns it (its keys are its own contract, read only by
            :func:`~quadruped_dyn.analysis.criteria.compare.format_table`).
        table: The markdown table, None without robots.
        reason: Why there is no table, else None.
        recipe: How the rows were computed, in words.
    """

    robots: tuple[str, ...]
    quick: bool
    froude: float
    rows: tuple[dict[str, Any], ...]
    table: str | None
    reason: str | None
    recipe: str

    def to_json(self) -> dict[str, Any]:
        """The ``comparison`` object of report.json."""
        out: dict[str, Any] = {
            "robots": list(self.robots),
            "quick": self.quick,
            "froude": self.froude,
            "rows": list(self.rows),
            "table": self.table,
        }
        if self.reason is not None:
            out["reason"] = self.reason
        out["recipe"] = self.recipe
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Comparison:
        """Inverse of :meth:`to_json`."""
        return cls(
            robots=tuple(d["robots"]),
            quick=d["quick"],
            froude=d["froude"],
            rows=tuple(d["rows"]),
            table=d["table"],
            reason=d.get("reason"),
            recipe=d["recipe"],
        )


@dataclass(frozen=True)
class RunFacts:
    """Facts of one run, not of the results: never in report.json (same inputs, same bytes).

    Attributes:
        runtime_s: Wall time of :func:`build_report` [s].
        sweep_directory: The sweep's cache directory.
        cached: Sweep points found in the cache.
        computed: Sweep points computed by this run.
    """

    runtime_s: float
    sweep_directory: Path
    cached: int
    computed: int


@dataclass(frozen=True, eq=False)
class Report:
    """The reproduction report; :meth:`to_json` is report.json (docs/report-json.md).

    Compare two reports by their :meth:`to_json` (the grids are numpy arrays).

    Attributes:
        robot: The robot's parameters.
        inputs: The paper's experimental inputs.
        settings: What was computed.
        stability: Sec. 4.
        max_speed: Sec. 5.
        energy: Sec. 6-7, per gait in report order.
        gait_selection: Sec. 8.3.3, per speed in ascending order.
        paper_comparison: The paper's numbers and the engine's (Collie-2 only, else empty).
        paper_comparison_reason: Why ``paper_comparison`` is empty, else None.
        grid_scaling: The grid's scaling to the robot.
        conclusions: The five conclusions (empty until judged).
        comparison: The cross-robot table.
        figures: Figure name -> PNG file name in the report directory (empty until drawn).
        figure_captions: Figure name -> its caption in report.md, for the figures whose caption
            depends on what was drawn (the energy-period and walk figures).
        sweep_points: Number of points of the sweep.
        assumptions: The assumptions ledger (empty in a file written before it existed).
        assumptions_note: How to read its ``conclusions`` (qualitative mapping).
        assumptions_influence: Influence group -> how it acts, in words (``"qualitative: ..."``
            or ``"none: ..."``).
        t_opt_explanation: Why trot's fitted T_opt is not the paper's 0.8 s (None in a file
            written before it existed).
        paper_mode: The pipeline under the paper's idealisations and the five conclusions under
            it (:mod:`.paper_mode`; None in a file written before it existed).
        sizing: Actuator sizing of the key walks and the torque for eq. 17's speed
            (:mod:`.sizing`; None in a file written before it existed).
        sensitivity: The conclusions along each assumed input (:mod:`.sensitivity`; None in a
            file written before it existed).
        simulation: The MuJoCo runs of the key walks (:mod:`.simulation`; None in a file
            written before it existed).
        run: Facts of the run that made it (None when read from a file).
    """

    robot: RobotSummary
    inputs: Inputs
    settings: ReportSettings
    stability: Stability
    max_speed: MaxSpeed
    energy: Mapping[str, GaitEnergy]
    gait_selection: tuple[GaitChoice, ...]
    paper_comparison: tuple[PaperRow, ...]
    paper_comparison_reason: str | None
    grid_scaling: GridScaling
    comparison: Comparison
    sweep_points: int
    conclusions: tuple[Conclusion, ...] = ()
    figures: Mapping[str, str] = field(default_factory=dict)
    figure_captions: Mapping[str, str] = field(default_factory=dict)
    assumptions: tuple[Assumption, ...] = ()
    assumptions_note: str | None = None
    assumptions_influence: Mapping[str, str] = field(default_factory=dict)
    t_opt_explanation: TOptExplanation | None = None
    paper_mode: PaperMode | None = None
    sizing: ActuatorSizing | None = None
    sensitivity: Sensitivity | None = None
    simulation: Simulation | None = None
    run: RunFacts | None = None

    @property
    def is_paper_robot(self) -> bool:
        """Whether the robot is the paper's (its inputs and stated results are its own)."""
        return self.robot.name == COLLIE2

    def to_json(self) -> dict[str, Any]:
        """report.json's content: its keys in order, NaN and infinities as None."""
        out: dict[str, Any] = {
            "robot": self.robot.to_json(),
            "inputs": self.inputs.to_json(),
            "settings": self.settings.to_json(),
            "stability": self.stability.to_json(),
            "max_speed": self.max_speed.to_json(),
            "energy": {g: e.to_json() for g, e in self.energy.items()},
            "gait_selection": [s.to_json() for s in self.gait_selection],
            "paper_comparison": [r.to_json() for r in self.paper_comparison],
        }
        if self.paper_comparison_reason is not None:
            out["paper_comparison_reason"] = self.paper_comparison_reason
        out.update(
            grid_scaling=self.grid_scaling.to_json(),
            conclusions=[c.to_json() for c in self.conclusions],
            comparison=self.comparison.to_json(),
            figures=dict(self.figures),
            figure_captions=dict(self.figure_captions),
            sweep={"directory": "sweep", "points": self.sweep_points},
        )
        if self.assumptions:
            out["assumptions"] = [a.to_json() for a in self.assumptions]
        if self.assumptions_note is not None:
            out["assumptions_note"] = self.assumptions_note
        if self.assumptions_influence:
            out["assumptions_influence"] = dict(self.assumptions_influence)
        if self.t_opt_explanation is not None:
            out["t_opt_explanation"] = self.t_opt_explanation.to_json()
        if self.paper_mode is not None:
            out["paper_assumptions"] = self.paper_mode.to_json()
            out["conclusions_paper_assumptions"] = [
                c.to_json() for c in self.paper_mode.conclusions
            ]
        if self.sizing is not None:
            out["sizing"] = self.sizing.to_json()
        if self.sensitivity is not None:
            out["sensitivity"] = self.sensitivity.to_json()
        if self.simulation is not None:
            out["simulation"] = self.simulation.to_json()
        return json_safe(out)

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Report:
        """The report of a parsed report.json (``run`` is None).

        Args:
            d: ``json.loads`` of a report.json.

        Raises:
            InvalidInput: If a key is missing or a value has the wrong type.
        """
        try:
            st = d["stability"]
            return cls(
                robot=RobotSummary(**d["robot"]),
                inputs=Inputs(**d["inputs"]),
                settings=ReportSettings.from_json(d["settings"]),
                stability=Stability(
                    pace=PaceResult.from_json(st["pace"]), trot=TrotResult.from_json(st["trot"])
                ),
                max_speed=MaxSpeed.from_json(d["max_speed"]),
                energy={g: GaitEnergy.from_json(e) for g, e in d["energy"].items()},
                gait_selection=tuple(GaitChoice.from_json(s) for s in d["gait_selection"]),
                paper_comparison=tuple(PaperRow.from_json(r) for r in d["paper_comparison"]),
                paper_comparison_reason=d.get("paper_comparison_reason"),
                grid_scaling=GridScaling(
                    **{k: v for k, v in d["grid_scaling"].items() if k != "ratio"}
                ),
                comparison=Comparison.from_json(d["comparison"]),
                sweep_points=d["sweep"]["points"],
                conclusions=tuple(Conclusion(**c) for c in d["conclusions"]),
                figures=dict(d["figures"]),
                figure_captions=dict(d.get("figure_captions", {})),
                assumptions=tuple(Assumption.from_json(a) for a in d.get("assumptions", [])),
                assumptions_note=d.get("assumptions_note"),
                assumptions_influence=dict(d.get("assumptions_influence", {})),
                t_opt_explanation=TOptExplanation.from_json(d["t_opt_explanation"])
                if "t_opt_explanation" in d
                else None,
                **_paper_mode_and_sizing(d),
                sensitivity=_sensitivity(d),
                simulation=Simulation.from_json(d["simulation"]) if "simulation" in d else None,
            )
        except (KeyError, TypeError, AttributeError) as exc:
            raise InvalidInput(
                "report.json", f"{type(exc).__name__}: {exc}; see docs/report-json.md"
            ) from exc


def _paper_mode_and_sizing(d: dict[str, Any]) -> dict[str, Any]:
    """The ``paper_mode`` and ``sizing`` fields of :meth:`Report.from_json` (absent: None)."""
    from quadruped_dyn.analysis.report.paper_mode import PaperMode
    from quadruped_dyn.analysis.report.sizing import ActuatorSizing

    out: dict[str, Any] = {}
    if "paper_assumptions" in d:
        out["paper_mode"] = PaperMode.from_json(
            d["paper_assumptions"], d.get("conclusions_paper_assumptions", []), d
        )
    if "sizing" in d:
        out["sizing"] = ActuatorSizing.from_json(d["sizing"])
    return out


def _sensitivity(d: dict[str, Any]) -> Sensitivity | None:
    """report.json's ``sensitivity`` read back (None when absent)."""
    if "sensitivity" not in d:
        return None
    from quadruped_dyn.analysis.report.sensitivity import Sensitivity

    return Sensitivity.from_json(d["sensitivity"])
