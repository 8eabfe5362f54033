"""Attacks on the command line's numbers: every numeric option of every subcommand (docs/limits.md).

The numeric options are found in the argparse parsers themselves (an option whose type turns
``"1"`` into a number or a tuple of numbers), so that a new option is attacked without being
listed here. Each gets the edge values (0, negative, 1e308, NaN, ±inf, the subnormal 1e-320, words
that are not numbers) and hypothesis's numbers, on an otherwise tiny run (8 samples per cycle, one
cycle, one sweep point). Every case must end, within a time bound, either

* in a result (exit 0, or 1 for computed but infeasible, unstable or diverged) that prints no NaN
  or infinity as a number, or
* in exactly one line ``quadruped-dyn CMD: error: ...`` with exit status 2;

never in a traceback, exit status 3 (the internal-error path: an exception the program did not
expect) or a hang. The commands run in this process (``main([...])``, output captured).

``viz`` and ``report`` stop where their work starts, after every check of their numbers (a meshcat
page takes 2-5 s, a report minutes; tests/test_viz.py and tests/test_report.py run them): the stop
is a function replaced by one raising :class:`_WorkReached`, which ends the case as a result.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import re
import signal
import time
from dataclasses import dataclass

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadruped_dyn.cli.main import SUBCOMMANDS, main, parser

#: The values of the brief, each given to every numeric option.
EDGES = ("0", "-1", "1e308", "nan", "inf", "-inf", "1e-320", "abc", "", "1e", "0x10", "--")
#: Seconds a case may take before it counts as a hang (the slowest measured case takes 2 s).
CASE_SECONDS = 30.0
#: Where the work of a command starts, for the commands that stop there (module docstring).
WORK_STARTS = {
    "viz": "quadruped_dyn.viz.local_viewer",
    "report": "quadruped_dyn.analysis.report.points.run",
}
_NUMBER_WORD = re.compile(r"(?<![\w.])[-+]?(nan|inf|infinity)(?![\w])", re.IGNORECASE)


class _Hang(BaseException):
    """Raised by the alarm in a case that ran past CASE_SECONDS (not an Exception: main lets it
    through)."""


class _WorkReached(BaseException):
    """Raised where the work of ``viz`` or ``report`` starts: every number was accepted."""


@dataclass(frozen=True)
class Outcome:
    status: int | str
    out: str
    err: str
    seconds: float


def _alarm(signum, frame):
    raise _Hang


def run_cli(argv: list[str], seconds: float = CASE_SECONDS) -> Outcome:
    """``main(argv)`` in this process with stdout and stderr captured, bounded in time."""
    out, err = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    t0 = time.perf_counter()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                status: int | str = main(argv)
            except SystemExit as exc:  # argparse's usage errors
                status = exc.code if isinstance(exc.code, int) else 2
            except _WorkReached:
                status = "work"
    except _Hang:
        status = "hang"
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    return Outcome(status, out.getvalue(), err.getvalue(), time.perf_counter() - t0)


def _is_numeric(action: argparse.Action) -> bool:
    if not action.option_strings or action.type is None or action.nargs == 0:
        return False
    try:
        value = action.type("1")  # type: ignore[operator]
    except (argparse.ArgumentTypeError, ValueError, TypeError):
        return False
    if isinstance(value, tuple):
        return bool(value) and all(isinstance(x, int | float) for x in value)
    return isinstance(value, int | float)


def numeric_options() -> list[tuple[str, str, str]]:
    """``(command, option, help)`` of every numeric option of every subcommand."""
    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    found = []
    for command, p in sub.choices.items():
        for action in p._actions:
            if _is_numeric(action):
                found.append((command, action.option_strings[-1], action.help or ""))
    return found


OPTIONS = numeric_options()


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A folder with a planned trot of 8 samples (one cycle) for simulate and viz."""
    folder = tmp_path_factory.mktemp("cli_numbers")
    walk = folder / "trot.npz"
    done = run_cli(
        ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", "--samples-per-cycle",
         "8", "--cycles", "1", "--out", str(walk)]
    )  # fmt: skip
    assert done.status in (0, 1) and walk.exists(), done.err
    return folder


def base_args(command: str, help_text: str, folder, n: int) -> list[str]:
    """The tiny run of ``command``; ``n`` makes its output folder or file new."""
    walk = str(folder / "trot.npz")
    tiny_walk = ["--samples-per-cycle", "8"]
    if command == "stance":
        return ["stance"]
    if command == "plan":
        return ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", *tiny_walk,
                "--cycles", "1"]  # fmt: skip
    if command == "simulate":  # options of one engine say so first in their help
        engine = "mujoco" if help_text.startswith("mujoco") else "pinocchio"
        return ["simulate", walk, "--engine", engine, "--cycles", "1"]
    if command == "viz":
        return ["viz", walk, "--out", str(folder / f"page{n}.html")]
    if command == "report":
        return ["report", "--quick", "--gaits", "trot", "--compare", "none", "--no-progress",
                "--workers", "1", "--out", str(folder / f"report{n}")]  # fmt: skip
    if command == "sweep":
        return ["sweep", "--gaits", "trot", "--periods", "0.8", "--strides", "0.1", *tiny_walk,
                "--workers", "1", "--no-progress", "--out", str(folder / f"sweep{n}")]  # fmt: skip
    if command == "size":
        return ["size", "--gait", "trot", "--speed", "0.1", "--periods", "0.8", *tiny_walk]
    raise AssertionError(f"no tiny run for the new subcommand {command!r}: add one here")


def with_value(argv: list[str], option: str, value: str) -> list[str]:
    """``argv`` with ``option`` set to ``value`` (as ``--opt=VALUE``: '-1' stays a value)."""
    argv = list(argv)
    if option in argv:
        i = argv.index(option)
        del argv[i : i + 2]
    return [*argv, f"{option}={value}"]


def problems(command: str, o: Outcome) -> list[str]:
    """What is wrong with a case's outcome (empty when it is one of the two valid endings)."""
    bad = []
    errors = [ln for ln in o.err.replace("\r", "\n").splitlines() if ": error:" in ln]
    if o.status == "hang":
        bad.append(f"hang: still running after {CASE_SECONDS} s")
    elif "Traceback" in o.err or "Traceback" in o.out:
        bad.append("traceback")
    elif o.status in (0, 1, "work"):
        if errors:
            bad.append(f"a result with an error line: {errors[0]}")
        if m := _NUMBER_WORD.search(o.out):
            line = next(ln for ln in o.out.splitlines() if m.group(0) in ln)
            bad.append(f"a result printing {m.group(0)!r}: {line.strip()}")
    elif o.status == 2:
        if len(errors) != 1 or not errors[0].startswith(f"quadruped-dyn {command}: error: "):
            bad.append(f"exit 2 without one error line: {errors}")
    else:
        bad.append(f"exit status {o.status}: {errors[-1] if errors else o.err[-300:]}")
    return bad


@pytest.fixture
def stops(monkeypatch):
    """The functions where viz and report start their work raise _WorkReached."""

    def reached(*args, **kwargs):
        raise _WorkReached

    for target in WORK_STARTS.values():
        monkeypatch.setattr(target, reached)


def test_every_subcommand_has_its_numeric_options_found():
    commands = {c for c, _, _ in OPTIONS}
    assert {m.rsplit(".", 1)[1] for m in SUBCOMMANDS} == commands
    found = {(c, o) for c, o, _ in OPTIONS}
    some = {("plan", "--period"), ("plan", "--stride"), ("simulate", "--dt"),
            ("simulate", "--stiffness"), ("sweep", "--periods"), ("sweep", "--workers"),
            ("report", "--samples-per-cycle"), ("viz", "--aspect"), ("size", "--speed"),
            ("stance", "--height")}  # fmt: skip
    assert some <= found
    assert ("plan", "--out") not in found and ("sweep", "--gaits") not in found


@pytest.mark.parametrize(("command", "option", "help_text"), OPTIONS, ids=lambda x: x[:24])
def test_edge_values_end_in_a_result_or_one_line(tiny, stops, command, option, help_text):
    failures = []
    for n, value in enumerate(EDGES):
        argv = with_value(base_args(command, help_text, tiny, n), option, value)
        o = run_cli(argv)
        failures += [f"{option}={value!r}: {p}" for p in problems(command, o)]
    assert not failures, "\n".join(failures)


def _numbers() -> st.SearchStrategy[str]:
    """Numbers as a user types them: any float (NaN, inf, subnormal), integers, lists, words.

    Integers are those outside (20, 10^5]: there a valid count's work grows with it (samples,
    cycles), which the benchmarks measure; the limits' boundaries are tested in test_limits.
    """
    floats = st.floats(allow_nan=True, allow_infinity=True).map(repr)
    ints = st.integers(-(10**30), 10**30).filter(lambda n: n <= 20 or n > 10**5).map(str)
    lists = st.lists(st.one_of(floats, ints), min_size=1, max_size=3).map(",".join)
    words = st.text(alphabet="0123456789.eE+-_x ,nainf", max_size=8)
    return st.one_of(floats, ints, lists, words, st.sampled_from(EDGES))


@settings(
    max_examples=40,
    deadline=None,  # each case has its own bound, CASE_SECONDS
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(data=st.data())
def test_fuzzed_numbers_end_in_a_result_or_one_line(tiny, stops, data):
    command, option, help_text = data.draw(st.sampled_from(OPTIONS), label="option")
    value = data.draw(_numbers(), label="value")
    o = run_cli(with_value(base_args(command, help_text, tiny, 99), option, value))
    assert not problems(command, o), f"{command} {option}={value!r}: {problems(command, o)}"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["stance", "--height=1e308"], "invalid height: 1e+308"),
        (
            ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", "--mu=1e-4"],
            "invalid mu: 0.0001; must be >= 0.01",
        ),
        (
            ["plan", "--gait", "trot", "--period", "0.8", "--stride", "0.1", "--trot-tmax-s0=1e3"],
            "invalid T_max_at_S0: 1000.0",
        ),
        (
            [
                "plan",
                "--gait",
                "trot",
                "--period",
                "0.8",
                "--stride",
                "0.1",
                "--xi-limit-deg=1e308",
            ],
            "invalid xi_limit",
        ),
        (
            ["sweep", "--periods", "0.8", "--strides", "0.1", "--swing-height=1e308"],
            "invalid swing_height: 1e+308 m; valid range [0, 2] m",
        ),
        (["size", "--gait", "trot", "--speed", "0.1", "--periods=1e-320"], "invalid periods"),
        (["size", "--gait", "trot", "--speed=1e308"], "invalid speed: 1e+308 m/s"),
        (["viz", "x.npz", "--aspect=1e-320"], "invalid aspect: 1e-320"),
    ],
)
def test_values_that_failed_name_what_is_wrong(argv, message, capsys, tmp_path, monkeypatch):
    """Before the fixes: LinAlgError (stance --height 1e308, sweep --swing-height 1e308),
    OverflowError (--trot-tmax-s0 1e3, size --periods 1e308), ZeroDivisionError (size --periods
    1e-320), 145 s for 8 samples (plan --mu 1e-5), 'invalid xi_limit: inf' for a period, and a
    camera target of NaN (viz --aspect 1e-320)."""
    monkeypatch.chdir(tmp_path)
    if "sweep" in argv:
        argv = [*argv, "--out", str(tmp_path / "s"), "--no-progress"]
    o = run_cli(argv)
    assert o.status == 2 and not problems(argv[0], o), (o.status, o.err)
    assert message in o.err.strip().splitlines()[-1]


def test_a_subnormal_mujoco_step_is_refused_by_the_step_limit(tiny):
    """--timestep 1e-320 raised OverflowError (an infinite steps per sample rounded)."""
    o = run_cli(["simulate", str(tiny / "trot.npz"), "--engine", "mujoco", "--timestep=1e-320"])
    assert o.status == 2 and "inf steps, above the limit of 1,000,000 steps" in o.err


def test_a_microscopic_stride_prints_no_infinity(capsys):
    """P = E_e / (V_G T) overflows at V_G = 1.6e-320 m/s: said in words, not as 'inf J/m'."""
    o = run_cli(["plan", "--gait", "trot", "--period", "0.8", "--stride=1e-320",
                 "--samples-per-cycle", "8", "--cycles", "1"])  # fmt: skip
    assert o.status in (0, 1) and not problems("plan", o)
    assert "beyond float64" in o.out
    assert math.isfinite(float(re.search(r"Joule loss per cycle \(eq. 21\): (\S+) J", o.out)[1]))


def test_valid_numbers_of_viz_and_report_reach_their_work(tiny, stops):
    """The stops are where the work starts: valid numbers get there, and only they do."""
    viz = base_args("viz", "", tiny, 0)
    assert run_cli(with_value(viz, "--aspect", "1.5")).status == "work"
    assert run_cli(with_value(viz, "--aspect", "11")).status == 2
    report = base_args("report", "", tiny, 0)
    assert run_cli(with_value(report, "--xi-limit-deg", "12")).status == "work"
    assert run_cli(with_value(report, "--xi-limit-deg", "1e308")).status == 2
