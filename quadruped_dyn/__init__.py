"""quadruped_dyn: rigid-body dynamics of dynamic quadruped walking, on Pinocchio and ProxSuite.

The public API, by the paper's pipeline (equation numbers are Kimura, Shimoyama and Miura's):

* :class:`Robot` (``Robot.collie2()``, ``Robot.from_urdf``, ``from_model``,
  ``from_robot_wrapper``, ``from_mjcf``, ``to_robot_wrapper``) and :func:`get_robot`;
* :func:`compute_terms` -> :class:`DynamicsTerms` (A, g, C, E, h of eq. 2 and 32);
* :func:`compute_projection` -> :class:`Projection` (P, Q, E_p, f(u), ẍ(u) of eq. 37-40);
* :func:`solve_torques` (one sample) and :func:`solve_sequence` (warm-started), with the
  ``"lagrange"`` solver (eq. 27), the ``"proxsuite"`` QP (contact conditions b.1, b.2, centre of
  pressure, torque limits, torque or Joule objective) or any installed qpsolvers solver
  (``"qpsolvers:quadprog"``, ...; :func:`solver_names`, ``docs/solvers.md``);
* :class:`Trajectory` files with their typed :class:`TrajectoryMeta` (``docs/trajectory-file.md``)
  and the energies of eq. (20)-(22);
* modules loaded on demand: :mod:`quadruped_dyn.viz` (meshcat), :mod:`quadruped_dyn.plots`
  (PNG figures of a walk's torques and contact forces), :mod:`quadruped_dyn.replay` (Pinocchio
  forward dynamics), :mod:`quadruped_dyn.mujoco_sim` (MuJoCo).

Layers (docs/architecture.md), each importing only the ones below it, checked by import-linter:
the engine core (this package's modules) <- :mod:`planners` (motion) <-
:mod:`quadruped_dyn.analysis` (criteria, sweeps, report) <- :mod:`quadruped_dyn.cli`.
"""

from quadruped_dyn._heap import pad_heap_top as _pad_heap_top
from quadruped_dyn.contact import ContactSettings, Violation
from quadruped_dyn.dynamics import DynamicsTerms, compute_terms
from quadruped_dyn.energy import CycleEnergy, cycle_energy, energy_consumption, joule_loss
from quadruped_dyn.exceptions import (
    InfeasibleContact,
    InvalidInput,
    InvalidMJCF,
    InvalidURDF,
    QuadrupedDynError,
    SingularConfiguration,
    SolverError,
    UnknownFrame,
    UnknownGait,
    UnknownJoint,
    UnknownLeg,
    UnknownRobot,
    UnreachableTarget,
)
from quadruped_dyn.projection import Projection, compute_projection
from quadruped_dyn.registry import get_robot, robot_names
from quadruped_dyn.robot import Robot
from quadruped_dyn.solvers import (
    LagrangeSolver,
    ProxQPSolver,
    QPSolversSolver,
    TorqueProblem,
    TorqueSolution,
    build_problem,
    make_solver,
    solver_names,
)
from quadruped_dyn.torques import SequenceSolution, solve_sequence, solve_torques
from quadruped_dyn.trajectory import Trajectory
from quadruped_dyn.trajectory_meta import SampleViolation, TrajectoryMeta

__version__ = "0.1.0"

_pad_heap_top()  # glibc keeps the top of its heap for the next batch's temporaries (_heap.py)

__all__ = [
    "ContactSettings",
    "CycleEnergy",
    "DynamicsTerms",
    "InfeasibleContact",
    "InvalidInput",
    "InvalidMJCF",
    "InvalidURDF",
    "LagrangeSolver",
    "Projection",
    "ProxQPSolver",
    "QPSolversSolver",
    "QuadrupedDynError",
    "Robot",
    "SampleViolation",
    "SequenceSolution",
    "SingularConfiguration",
    "SolverError",
    "TorqueProblem",
    "TorqueSolution",
    "Trajectory",
    "TrajectoryMeta",
    "UnknownFrame",
    "UnknownGait",
    "UnknownJoint",
    "UnknownLeg",
    "UnknownRobot",
    "UnreachableTarget",
    "Violation",
    "build_problem",
    "compute_projection",
    "compute_terms",
    "cycle_energy",
    "energy_consumption",
    "get_robot",
    "joule_loss",
    "make_solver",
    "robot_names",
    "solve_sequence",
    "solve_torques",
    "solver_names",
]
