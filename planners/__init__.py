"""planners: gaits, contact schedules, roll pendulums, leg motion and whole-body trajectories.

Modules: :mod:`planners.gaits` (the gait records, schedules, eq. 11), :mod:`planners.pendulum`
(App. B, sec. 4), :mod:`planners.static_margin` (the static walk's criterion, sec. 1),
:mod:`planners.swing` (App. C, sec. 5), :mod:`planners.support` (sec. 6.2.2),
:mod:`planners.shift` (a point-foot crawl's centre-of-mass shift into its support triangles),
:mod:`planners.wholebody` (whole-body walks and their torques).
"""

from planners.gaits import GAITS, Gait, GaitRecord, contact_schedule, make_gait, walking_speed
from planners.pendulum import PacePendulum, TrotPendulum, pace_pendulum_parameters
from planners.swing import SwingTrajectory, max_speed_analysis
from planners.wholebody import (
    WalkPlan,
    WalkResult,
    WalkSpec,
    WalkSummary,
    plan_and_solve,
    plan_walk,
    standing_configuration,
)

__all__ = [
    "GAITS",
    "Gait",
    "GaitRecord",
    "PacePendulum",
    "SwingTrajectory",
    "TrotPendulum",
    "WalkPlan",
    "WalkResult",
    "WalkSpec",
    "WalkSummary",
    "contact_schedule",
    "make_gait",
    "max_speed_analysis",
    "pace_pendulum_parameters",
    "plan_and_solve",
    "plan_walk",
    "standing_configuration",
    "walking_speed",
]
