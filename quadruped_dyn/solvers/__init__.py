"""Torque solvers. Adding one: a module with a :class:`TorqueSolver` subclass and a registry line.

The registry (:mod:`quadruped_dyn.solvers.registry`) maps names to factories and capability
flags; ``docs/solvers.md`` describes the problem, the standard form and how to add a solver.
"""

from quadruped_dyn.solvers.base import (
    OBJECTIVES,
    Capabilities,
    QPResult,
    StandardForm,
    TorqueProblem,
    TorqueSolution,
    TorqueSolver,
    WrenchQP,
    build_problem,
    objective_weights,
)
from quadruped_dyn.solvers.diagnosis import QPTorqueSolver, diagnose_unsolved, elastic_qp
from quadruped_dyn.solvers.lagrange import LagrangeSolver, kkt_system_27
from quadruped_dyn.solvers.proxqp import ProxQPSolver
from quadruped_dyn.solvers.qpsolvers_backend import QPSolversSolver
from quadruped_dyn.solvers.registry import (
    DEFAULT_SOLVER,
    SOLVER_FAMILIES,
    SOLVERS,
    SolverEntry,
    check_solver_name,
    make_solver,
    solver_argument,
    solver_capabilities,
    solver_names,
)

__all__ = [
    "DEFAULT_SOLVER",
    "OBJECTIVES",
    "SOLVERS",
    "SOLVER_FAMILIES",
    "Capabilities",
    "LagrangeSolver",
    "ProxQPSolver",
    "QPResult",
    "QPSolversSolver",
    "QPTorqueSolver",
    "SolverEntry",
    "StandardForm",
    "TorqueProblem",
    "TorqueSolution",
    "TorqueSolver",
    "WrenchQP",
    "build_problem",
    "check_solver_name",
    "diagnose_unsolved",
    "elastic_qp",
    "kkt_system_27",
    "make_solver",
    "objective_weights",
    "solver_argument",
    "solver_capabilities",
    "solver_names",
]
