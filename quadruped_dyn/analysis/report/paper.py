"""The paper's stated results (Collie-2) and the paper-versus-engine table of report.md.

:data:`PAPER_VALUES` are used for this side-by-side comparison only, never in a computation: the
engine's numbers are its own. The paper's experimental *inputs* are settings
(:class:`~.settings.ReportSettings`), not results.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from planners.pendulum import TROT_T_MAX_S0_PAPER
from quadruped_dyn.analysis.report.energy import GaitEnergy
from quadruped_dyn.analysis.report.max_speed import MaxSpeed
from quadruped_dyn.analysis.report.model import PaperRow, RobotSummary
from quadruped_dyn.analysis.report.settings import TROT
from quadruped_dyn.analysis.report.stability import Stability

__all__ = ["PAPER_VALUES", "PaperValues", "paper_table"]


@dataclass(frozen=True)
class PaperValues:
    """Results the paper states for Collie-2 (for comparison only; never used in a computation).

    Attributes:
        pace_T_max: Pace maximum period [s] (sec. 4.3).
        trot_T_max_S6: Trot maximum period at S = 6 cm [s] (sec. 4.2).
        S_max: Maximum stride at T_max = 0.8 s [m] (sec. 5, eq. 14).
        type: Maximum-speed type (sec. 5).
        T_opt_trot: Trot period of least energy [s] (sec. 8.2.3).
        U_limit: Hip pitch torque limit [N·m] (sec. 5).
        J: Swing-leg inertia [kg m²] (sec. 5).
        l: Leg length [m] (sec. 5).
        pace_unstable_above: Period above which pace was unstable [s] (sec. 8.2.1).
    """

    pace_T_max: float = 0.85
    trot_T_max_S6: float = 0.6
    S_max: float = 0.3
    type: str = "a"
    T_opt_trot: float = 0.8
    U_limit: float = 1.15
    J: float = 0.0153
    l: float = 0.3  # noqa: E741 (the paper's symbol)
    pace_unstable_above: float = 0.9


PAPER_VALUES = PaperValues()
"""The paper's stated results (:class:`PaperValues`)."""


def _rel(engine: float | str | None, paper: float | str) -> float:
    """(engine - paper) / paper; for strings 0 if equal else NaN; NaN without a value."""
    if isinstance(paper, str):
        return 0.0 if paper == engine else math.nan
    if engine is None or isinstance(engine, str) or not paper:
        return math.nan
    return (float(engine) - float(paper)) / float(paper)


def paper_table(
    robot: RobotSummary,
    stability: Stability,
    max_speed: MaxSpeed,
    energy: Mapping[str, GaitEnergy],
) -> tuple[PaperRow, ...]:
    r"""The paper's numbers beside the engine's, for Collie-2 (11 rows).

    The paper's b is implied by eq. (10) with its 10° and 0.85 s: :math:`b = 32\xi/T^2`; its
    trot :math:`T_{opt}` is compared with the median over the speeds of the fit's.

    Args:
        robot: The robot's parameters (Collie-2).
        stability: Sec. 4 results.
        max_speed: Sec. 5 results.
        energy: Sec. 6-7 results per gait.
    """
    pv = PAPER_VALUES
    pace, trot = stability.pace, stability.trot
    b_paper = 32.0 * math.radians(10.0) / pv.pace_T_max**2
    trot_topt = [x for x in energy[TROT].T_opt if math.isfinite(x)] if TROT in energy else []
    rows: list[tuple[str, float | str, float | str | None, str]] = [
        ("U_limit [N m] (sec. 5)", pv.U_limit, robot.torque_limit, "URDF effort, from sec. 5"),
        (
            "J [kg m²] (sec. 5)",
            pv.J,
            robot.swing_inertia,
            "Pinocchio crba; URDF shank mass calibrated on it",
        ),
        ("l [m] (sec. 5)", pv.l, robot.leg_length, "Pinocchio, hip pitch to sole"),
        (
            "b [1/s²] (eq. 8; implied by eq. 10 with 10°, 0.85 s)",
            b_paper,
            pace.b,
            "Pinocchio eq. 45; URDF hip_y calibrated on it",
        ),
        (
            "pace T_max [s] (eq. 10)",
            pv.pace_T_max,
            pace.T_max_eq10,
            "agreement by construction (hip_y calibration)",
        ),
        (
            "pace T_max [s] (exact pendulum)",
            pv.pace_T_max,
            pace.T_max_exact,
            "exact steady solution of eq. 8",
        ),
        (
            "trot T_max [s], S = 0 (input)",
            TROT_T_MAX_S0_PAPER,
            trot.T_max_S0,
            "input: the tolerance is calibrated on it",
        ),
        (
            "trot T_max [s], S = 6 cm (prediction)",
            pv.trot_T_max_S6,
            trot.T_max_S6,
            "predicted by the diagonal pendulum",
        ),
        ("S_max [m] at T_max = 0.8 s (eq. 14)", pv.S_max, max_speed.S_max, "eq. 14"),
        ("type (sec. 5)", pv.type, max_speed.type, "S_max vs 2l"),
        (
            "T_opt trot [s] (median over speeds, model)",
            pv.T_opt_trot,
            float(np.median(trot_topt)) if trot_topt else math.nan,
            "dP/dT = 0 of fitted eq. 23",
        ),
    ]
    return tuple(
        PaperRow(quantity=name, paper=paper, engine=engine, rel_diff=_rel(engine, paper), note=note)
        for name, paper, engine, note in rows
    )
