"""The solver registry, capability flags, the standard QP form, and the fast path's interface."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest
import qpsolvers
from conftest import bent_stance_pose, rel_err

from quadruped_dyn import (
    InvalidInput,
    LagrangeSolver,
    ProxQPSolver,
    SolverError,
    build_problem,
    compute_projection,
    compute_terms,
    solve_sequence,
)
from quadruped_dyn.solvers import (
    SOLVERS,
    Capabilities,
    QPResult,
    TorqueSolver,
    WrenchQP,
    check_solver_name,
    make_solver,
    solver_argument,
    solver_capabilities,
    solver_names,
)

INSTALLED = tuple(sorted(qpsolvers.available_solvers))


@pytest.fixture(scope="module")
def trot(collie2):
    from planners.wholebody import WalkSpec, plan_walk

    plan = plan_walk(
        collie2, WalkSpec(gait="trot", period=0.8, stride=0.1, samples_per_cycle=24, cycles=1)
    )
    return (collie2, plan.q, plan.v, plan.a, plan.contact)


def test_names_and_patterns():
    assert solver_names() == ("lagrange", "proxsuite", "qpsolvers:NAME")
    full = solver_names(installed=True)
    assert full == ("lagrange", "proxsuite", *(f"qpsolvers:{n}" for n in INSTALLED))
    assert {"qpsolvers:quadprog", "qpsolvers:osqp"} <= set(full)
    for name in full:
        solver = make_solver(name)
        assert solver.name == name
        assert solver.capabilities == solver_capabilities(name)
        assert check_solver_name(name) == name
    assert solver_capabilities("lagrange") == Capabilities(
        inequalities=False, batched_wrench=True, warm_start=False
    )
    assert solver_capabilities("proxsuite").warm_start
    assert SOLVERS["proxsuite"].factory is ProxQPSolver


def test_make_solver_passes_options():
    s = make_solver("proxsuite", eps_abs=1e-12, warm_start=False)
    assert isinstance(s, ProxQPSolver) and s.eps_abs == 1e-12 and s.kkt_tol == 1e-12
    assert not s.capabilities.warm_start  # the instance says what it does
    osqp = make_solver("qpsolvers:osqp", eps_abs=1e-7)
    assert osqp.options["eps_abs"] == 1e-7 and osqp.options["eps_rel"] == 1e-9  # the default


@pytest.mark.parametrize("name", ["magic", "qpsolvers:nope", "qpsolvers:", "QPSOLVERS:quadprog"])
def test_unknown_names_list_the_valid_ones(name):
    with pytest.raises(InvalidInput, match="solver") as err:
        make_solver(name)
    msg = str(err.value)
    assert all(n in msg for n in INSTALLED), msg
    if not name.startswith("qpsolvers:"):
        assert "lagrange" in msg and "proxsuite" in msg and "qpsolvers:NAME" in msg
    with pytest.raises(InvalidInput):
        check_solver_name(name)
    with pytest.raises(InvalidInput):
        solver_capabilities(name)


def test_not_installed_qpsolvers_solver():
    known = ("clarabel", "cvxopt", "daqp", "ecos", "gurobi", "highs", "mosek", "piqp", "scs")
    missing = next(n for n in known if n not in INSTALLED)
    with pytest.raises(InvalidInput, match=f"{missing!r} is not an installed qpsolvers solver"):
        make_solver(f"qpsolvers:{missing}")
    with pytest.raises(InvalidInput, match="a solver name is a string"):
        make_solver(3)


def test_entry_capabilities_declared_or_from_the_class():
    from quadruped_dyn.solvers import SolverEntry

    def factory(**options):
        return LagrangeSolver(**options)

    declared = Capabilities(inequalities=False)
    assert SolverEntry(factory, "a function", declared).capabilities is declared
    assert SolverEntry(LagrangeSolver, "a class").capabilities is LagrangeSolver.capabilities
    with pytest.raises(InvalidInput, match="not a TorqueSolver class"):
        _ = SolverEntry(factory, "a function, nothing declared").capabilities


def test_argparse_type(capsys):
    p = argparse.ArgumentParser(prog="x")
    p.add_argument("--solver", type=solver_argument, default="proxsuite")
    assert p.parse_args(["--solver", "qpsolvers:quadprog"]).solver == "qpsolvers:quadprog"
    assert p.parse_args([]).solver == "proxsuite"
    with pytest.raises(SystemExit) as exc:
        p.parse_args(["--solver", "magic"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "argument --solver: 'magic'; valid: lagrange, proxsuite, qpsolvers:NAME" in err
    assert "quadprog" in err


def _problem(robot, stance=("FR", "HR", "HL"), **kw):
    q = bent_stance_pose(robot, bend=0.5)
    terms = compute_terms(robot, q, np.zeros(robot.nv), stance=stance)
    proj = compute_projection(terms)
    u0 = np.linalg.lstsq(proj.QC, proj.rhs(np.zeros(robot.nv)), rcond=None)[0]
    return build_problem(robot, proj, proj.accelerations(u0), **kw)


@pytest.mark.parametrize("objective", ["torque", "joule"])
def test_standard_form(collie2, objective):
    prob = _problem(collie2, objective=objective)
    form = prob.standard_form()
    assert prob.standard_form() is form  # computed once
    P, q, G, h, A, b, lb, ub = form.astuple()
    assert G is prob.G and h is prob.c and A is prob.A_eq and b is prob.b_eq
    assert lb is prob.lb and ub is prob.ub
    np.testing.assert_array_equal(q, 0.0)
    rng = np.random.default_rng(0)
    for _ in range(3):  # ½ uᵀPu + qᵀu is the objective uᵀWu of eq. (26) / (21)
        u = rng.normal(size=collie2.k)
        assert 0.5 * u @ P @ u + q @ u == pytest.approx(u @ (prob.weights * u), rel=1e-14)
    # a new problem from dataclasses.replace does not inherit the cache
    other = dataclasses.replace(prob, b_eq=2 * prob.b_eq)
    assert other.standard_form() is not form
    np.testing.assert_array_equal(other.standard_form().b, 2 * prob.b_eq)


def test_orthonormal_form_has_the_same_solution_set(collie2):
    prob = _problem(collie2, stance=("FR", "HL"))
    form, ortho = prob.standard_form(), prob.standard_form(orthonormal=True)
    assert prob.standard_form(orthonormal=True) is ortho
    r = ortho.A.shape[0]
    assert r == np.linalg.matrix_rank(form.A)
    np.testing.assert_allclose(ortho.A @ ortho.A.T, np.eye(r), atol=1e-12)
    # same row space (projectors equal) and the same particular solution
    proj_rows = np.linalg.pinv(form.A) @ form.A
    np.testing.assert_allclose(ortho.A.T @ ortho.A, proj_rows, atol=1e-10)
    u0 = np.linalg.lstsq(form.A, form.b, rcond=None)[0]
    assert rel_err(ortho.A @ u0, ortho.b) < 1e-9
    assert rel_err(form.A @ np.linalg.pinv(ortho.A) @ ortho.b, form.b) < 1e-9
    # everything else is shared
    assert ortho.P is form.P and ortho.G is form.G and ortho.lb is form.lb
    # eq. (3) inconsistent on a rank-deficient QC: the unit-norm form is kept
    A_def = np.vstack([form.A, form.A[:1]])
    b_bad = np.concatenate([form.b, form.b[:1] + 1.0])
    bad = dataclasses.replace(prob, A_eq=A_def, b_eq=b_bad)
    assert bad.standard_form(orthonormal=True) is bad.standard_form()
    good = dataclasses.replace(prob, A_eq=A_def, b_eq=np.concatenate([form.b, form.b[:1]]))
    assert good.standard_form(orthonormal=True).A.shape[0] == r


class _PerSampleProx(ProxQPSolver):
    """ProxSuite that declines the fast path: only the capability flag differs."""

    capabilities = Capabilities(inequalities=True, batched_wrench=False, warm_start=True)


class _RecordingWrenchQP(WrenchQP):
    """A third-party workspace: quadprog through qpsolvers directly, counting its calls."""

    def __init__(self, calls: list):
        self.calls = calls

    def solve(self, H, g, A, b, C, l, u):  # noqa: E741
        self.calls.append(H.shape)
        up, lo = u < 1e20, l > -1e20
        x = qpsolvers.solve_qp(
            H, g, np.vstack([C[up], -C[lo]]), np.concatenate([u[up], -l[lo]]), A, b,
            solver="quadprog",
        )  # fmt: skip
        return QPResult(x, 1, {"status": "third-party"})


class _ThirdParty(TorqueSolver):
    """Not derived from any built-in solver: the fast path sees only its declared interface."""

    name = "third-party"
    capabilities = Capabilities(inequalities=True, batched_wrench=True, warm_start=False)

    def __init__(self, calls: list | None = None):
        super().__init__()
        self.calls = [] if calls is None else calls
        self._per_sample = make_solver("qpsolvers:quadprog")

    def _solve_u(self, problem):
        return self._per_sample._solve_u(problem)

    def wrench_qp(self, n, n_eq, n_in):
        return _RecordingWrenchQP(self.calls)


class _NoWorkspace(_ThirdParty):
    wrench_qp = TorqueSolver.wrench_qp


def test_fast_path_is_chosen_by_capabilities(trot):
    default = solve_sequence(*trot)
    assert all(s.info.get("path") == "trajectory" for s in default.solutions)
    declined = solve_sequence(*trot, solver=_PerSampleProx())
    assert not any(s.info.get("path") == "trajectory" for s in declined.solutions)
    np.testing.assert_array_equal(declined.feasible, default.feasible)

    class _Lagrange(LagrangeSolver):  # a subclass keeps the flags it inherits
        pass

    lag = solve_sequence(*trot, solver=_Lagrange())
    assert all(s.info.get("path") == "trajectory" for s in lag.solutions)


def test_fast_path_uses_only_the_declared_interface(trot, monkeypatch):
    """With the batched active set off, a third-party solver's workspace solves the QPs."""
    import quadruped_dyn.solvers.wrench as wrench

    default = solve_sequence(*trot)
    monkeypatch.setattr(wrench, "ACTIVE_SET_ROUNDS", 0)
    solver = _ThirdParty()
    third = solve_sequence(*trot, solver=solver)
    assert solver.calls, "the workspace was not used"
    assert sum(s.info.get("status") == "third-party" for s in third.solutions) == len(solver.calls)
    np.testing.assert_array_equal(third.feasible, default.feasible)
    # quadprog (exact active set) against the default's exact active set: round-off
    assert rel_err(third.u, default.u) < 1e-10
    with pytest.raises(SolverError, match="declares no wrench-space QP"):
        solve_sequence(*trot, solver=_NoWorkspace())


def test_sweep_points_take_a_solver_name():
    from quadruped_dyn.analysis.sweep import evaluate_walk, walk_params

    kw = dict(
        robot="collie2",
        gait="trot",
        period=0.8,
        stride=0.1,
        samples_per_cycle=24,
        cycles=1,
        mu=0.6,
        objective="torque",
        swing_height=0.03,
    )
    default = walk_params(**kw)
    assert "solver" not in default  # default points keep their keys
    assert walk_params(**kw, solver="proxsuite") == default
    point = walk_params(**kw, solver="qpsolvers:quadprog")
    assert point == {**default, "solver": "qpsolvers:quadprog"}
    with pytest.raises(InvalidInput, match="installed"):
        walk_params(**kw, solver="qpsolvers:nope")
    ref, res = evaluate_walk(default), evaluate_walk(point)
    assert ref.summary.feasible and res.summary.feasible
    assert rel_err(res.trajectory.u, ref.trajectory.u) < 1e-9  # quadprog: exact active set


def test_docs_worked_example_is_one_file_and_one_line(collie2, monkeypatch):
    """The "how to add a solver" example of docs/solvers.md, run as written."""
    import re

    from quadruped_dyn.robot import repository_root
    from quadruped_dyn.solvers import SolverEntry

    doc = (repository_root() / "docs" / "solvers.md").read_text()
    section = doc.split("## How to add a solver", 1)[1].split("\n## ", 1)[0]
    module, line = re.findall(r"```python\n(.*?)\n```", section, flags=re.S)
    ns: dict = {}
    exec(compile(module, "docs/solvers.md", "exec"), ns)  # noqa: S102 - our own docs
    entries = eval("{" + line.strip() + "}", {**ns, "SolverEntry": SolverEntry})  # noqa: S307
    for name, entry in entries.items():
        monkeypatch.setitem(SOLVERS, name, entry)
    assert "quadprog-direct" in solver_names()
    assert not solver_capabilities("quadprog-direct").batched_wrench
    from quadruped_dyn import solve_torques

    q = bent_stance_pose(collie2, bend=0.5)
    z = np.zeros(collie2.nv)
    for stance, mu in [(collie2.legs, 0.12), (("FR", "HR", "HL"), 0.3), (("FR", "HR"), 0.6)]:
        ref = solve_torques(collie2, q, z, z, stance=stance, mu=mu, solver="qpsolvers:quadprog")
        sol = solve_torques(collie2, q, z, z, stance=stance, mu=mu, solver="quadprog-direct")
        assert sol.solver == "quadprog-direct" and sol.status == ref.status
        assert [v.condition for v in sol.violations] == [v.condition for v in ref.violations]
        # the same algorithm on the same form; infeasible: the shared elastic QP's torques, good
        # to ~5e-5 N·m only (docs/solvers.md)
        assert rel_err(sol.u, ref.u) < (1e-10 if ref.feasible else 1e-4)
    assert not sol.feasible and sol.worst_violation().condition == "cop_y"  # sec. 3.2 pace pair
