"""Sweeps: stable keys, stored results, resuming, bitwise reproducibility, Dask, a real walk."""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from quadruped_dyn.analysis.sweep import (
    RESULTS_FILE,
    SORTED_FILE,
    check_walk_params,
    concurrently,
    describe_failure,
    load_results,
    load_sweep,
    point_key,
    run_sweep,
    shared_workers,
    walk_grid,
    walk_params,
    walk_point,
)
from quadruped_dyn.exceptions import (
    InvalidInput,
    InvalidURDF,
    QuadrupedDynWarning,
    UnknownGait,
    UnknownRobot,
)


def cheap(params: dict) -> dict:
    """A deterministic point function with awkward floats (they must round-trip bitwise)."""
    x = params["x"]
    return {"y": math.sin(x) / 3.0, "z": [math.exp(-x), x / 7.0], "nan": math.nan}


class Boom(RuntimeError):
    pass


def failing(params: dict) -> dict:
    if params["x"] == 5:
        raise Boom("point 5 fails")
    return cheap(params)


POINTS = [{"task": "cheap", "x": float(i), "tag": "t"} for i in range(10)]


def test_point_key_is_the_hash_of_canonical_json():
    a = {"b": 0.1, "a": [1, 2.5], "c": "x"}
    b = {"c": "x", "a": [1, 2.5], "b": 0.1}
    text = '{"a":[1,2.5],"b":0.1,"c":"x"}'
    assert point_key(a) == point_key(b) == hashlib.sha256(text.encode()).hexdigest()
    assert point_key({**a, "b": 0.1 + 1e-18}) == point_key(a)  # same double
    assert point_key({**a, "b": math.nextafter(0.1, 1)}) != point_key(a)
    with pytest.raises(InvalidInput, match="JSON"):
        point_key({"x": object()})


def test_serial_and_parallel_runs_are_bitwise_identical(tmp_path):
    one = run_sweep(cheap, POINTS, directory=tmp_path / "one", workers=1, progress=False)
    two = run_sweep(cheap, POINTS, directory=tmp_path / "two", workers=2, progress=False)
    assert (one.n_computed, one.n_cached) == (10, 0)
    assert (tmp_path / "one" / SORTED_FILE).read_bytes() == (
        tmp_path / "two" / SORTED_FILE
    ).read_bytes()
    assert one.points == tuple(POINTS) and two.points == tuple(POINTS)
    assert json.dumps(one.results) == json.dumps(two.results)
    assert one.results[3]["y"] == math.sin(3.0) / 3.0  # exact: floats round-trip by repr
    assert len((tmp_path / "two" / RESULTS_FILE).read_text().splitlines()) == 10


def test_interrupted_sweep_resumes_and_matches_an_uninterrupted_one(tmp_path):
    ref = run_sweep(cheap, POINTS, directory=tmp_path / "ref", workers=2, progress=False)
    work = tmp_path / "work"
    with pytest.raises(Boom):
        run_sweep(failing, POINTS, directory=work, workers=1, progress=False)
    stored = load_results(work)
    assert len(stored) == 5  # points 0..4 finished before point 5 raised
    assert not (work / SORTED_FILE).exists()
    again = run_sweep(cheap, POINTS, directory=work, workers=2, progress=False)
    assert (again.n_cached, again.n_computed) == (5, 5)
    assert (work / SORTED_FILE).read_bytes() == (tmp_path / "ref" / SORTED_FILE).read_bytes()
    # a third run computes nothing
    third = run_sweep(cheap, POINTS, directory=work, workers=2, progress=False)
    assert (third.n_cached, third.n_computed) == (10, 0)
    assert json.dumps(third.results) == json.dumps(ref.results)


def test_parallel_failure_keeps_finished_points(tmp_path):
    with pytest.raises(Boom):
        run_sweep(failing, POINTS, directory=tmp_path, workers=2, progress=False)
    stored = load_results(tmp_path)
    assert point_key(POINTS[5]) not in stored
    for v in stored.values():
        assert json.dumps(v["result"], sort_keys=True) == json.dumps(
            cheap(v["params"]), sort_keys=True
        )
    again = run_sweep(cheap, POINTS, directory=tmp_path, workers=2, progress=False)
    assert again.n_cached == len(stored) and again.n_computed == 10 - len(stored)


def worker_pid(params: dict) -> dict:
    """Which process computed the point (not deterministic: for the pool test only)."""
    return {"pid": os.getpid()}


def test_sweeps_in_a_shared_workers_block_share_one_pool(tmp_path):
    """The report's sweeps share their processes: the same two workers compute the sweeps of a
    block, a point's error leaves the pool usable for the next sweep, and the block's end
    shuts it down. Results equal those of a sweep with its own pool."""
    points = [{"x": float(i)} for i in range(6)]
    with shared_workers(2):
        a = run_sweep(worker_pid, points, directory=tmp_path / "a", workers=2, progress=False)
        with pytest.raises(Boom):
            run_sweep(failing, POINTS, directory=tmp_path / "f", workers=2, progress=False)
        b = run_sweep(worker_pid, points, directory=tmp_path / "b", workers=2, progress=False)
        own = run_sweep(cheap, POINTS, directory=tmp_path / "c", workers=2, progress=False)
        pids = {r["pid"] for r in a.results} | {r["pid"] for r in b.results}
        alive = {p.pid for p in multiprocessing.active_children()}
        assert os.getpid() not in pids and len(pids) <= 2 and pids <= alive
    assert not multiprocessing.active_children()  # shut down with the block
    alone = run_sweep(cheap, POINTS, directory=tmp_path / "d", workers=2, progress=False)
    assert (tmp_path / "c" / SORTED_FILE).read_bytes() == (
        tmp_path / "d" / SORTED_FILE
    ).read_bytes()
    assert json.dumps(own.results) == json.dumps(alone.results)
    c = run_sweep(worker_pid, points, directory=tmp_path / "e", workers=2, progress=False)
    assert not {r["pid"] for r in c.results} & pids  # outside the block: a pool of its own


def preloaded(params: dict) -> dict:
    return {"loaded": params["module"] in sys.modules}


def test_shared_workers_start_at_once_with_their_preloaded_modules(tmp_path):
    module = "xml.dom.minidom"  # imported by nothing a worker imports to compute `preloaded`
    point = {"module": module}
    with shared_workers(1):
        assert not multiprocessing.active_children()  # one worker: no pool
    with shared_workers(2, preload=[module]):
        assert len(multiprocessing.active_children()) == 2  # before any sweep
        res = run_sweep(preloaded, [point, {**point, "n": 1}], directory=tmp_path / "a",
                        workers=2, progress=False)  # fmt: skip
        assert all(r["loaded"] for r in res.results)
    res = run_sweep(preloaded, [point, {**point, "n": 1}], directory=tmp_path / "b", workers=2,
                    progress=False)  # fmt: skip
    assert not any(r["loaded"] for r in res.results)


def leaves_traces(params: dict) -> dict:
    """Print without flushing and register an exit handler that writes a file."""
    import atexit

    print(f"unflushed {params['x']}", end="")
    atexit.register(Path(params["file"]).write_text, "exit handler ran")
    return {"pid": os.getpid()}


def test_a_worker_skips_the_teardown_but_flushes_and_runs_the_points_exit_handlers(tmp_path, capfd):
    """Workers end with os._exit (no teardown, which the pool's shutdown waited ~0.4 s for):
    their exit status is 0, their unflushed output is written, and exit handlers that point code
    registered (after the worker's own) still run."""
    points = [{"x": float(i), "file": str(tmp_path / f"exit{i}")} for i in range(2)]
    with shared_workers(2):
        procs = multiprocessing.active_children()
        res = run_sweep(leaves_traces, points, directory=tmp_path / "a", workers=2,
                        progress=False)  # fmt: skip
    assert len(res.results) == 2 and not multiprocessing.active_children()
    assert [p.exitcode for p in procs] == [0, 0]
    out = capfd.readouterr().out
    for i in range(2):
        assert f"unflushed {float(i)}" in out
        assert (tmp_path / f"exit{i}").read_text() == "exit handler ran"


def invalid(params: dict) -> dict:
    if params["x"] == 5:
        raise InvalidInput("x", "5; must not be 5")
    return cheap(params)


def test_a_project_error_in_a_worker_reaches_the_sweep_as_itself(tmp_path):
    """Before: the error could not be unpickled in the sweep's process, which broke the pool
    (BrokenProcessPool, an internal error, instead of the point's one-line message)."""
    with pytest.raises(InvalidInput, match="invalid x: 5; must not be 5") as info:
        run_sweep(invalid, POINTS, directory=tmp_path, workers=2, progress=False)
    assert info.value.name == "x"
    with shared_workers(2):  # and a shared pool stays usable after it
        with pytest.raises(InvalidInput):
            run_sweep(invalid, POINTS, directory=tmp_path / "a", workers=2, progress=False)
        res = run_sweep(cheap, POINTS, directory=tmp_path / "b", workers=2, progress=False)
    assert len(res.results) == len(POINTS)


def slow(params: dict) -> dict:
    time.sleep(params["s"])
    return {"x": params["x"]}


def test_concurrently_runs_independent_steps_in_threads(tmp_path):
    """The report's explanation steps: each in a thread with parallel=True (their sweeps share
    the pool), in this thread one after the other otherwise; the same results either way."""
    seen = {}

    def step(name):
        def run():
            seen[name] = threading.current_thread().name
            res = run_sweep(cheap, POINTS, directory=tmp_path / name, workers=2, progress=False)
            return res.results

        return run

    with shared_workers(2):
        workers = {p.pid for p in multiprocessing.active_children()}
        got = concurrently({"a": step("a"), "b": step("b")}, parallel=True)
        time.sleep(0.5)  # the kernel's parent-death signal, were the step threads the parents
        alive = {p.pid for p in multiprocessing.active_children()}
        assert len(workers) == 2 and workers <= alive  # the ended threads killed no worker
    assert list(got) == ["a", "b"] and json.dumps(got["a"]) == json.dumps(got["b"])
    assert all(name.startswith("report-step") for name in seen.values())
    seen.clear()
    again = concurrently({"a": step("c"), "b": step("d")}, parallel=False)
    assert set(seen.values()) == {threading.current_thread().name}
    assert json.dumps(again) == json.dumps(got)


def test_concurrently_raises_a_steps_error_and_cancels_the_queued_points(tmp_path):
    """A step that fails ends the others: their queued points are cancelled (the running ones
    finish and are kept), and the error is the failing step's, not a cancellation."""

    def failing():
        raise Boom("a step fails")

    many = [{"x": float(i), "s": 0.2} for i in range(40)]  # 8 s of points for 2 workers
    out = tmp_path / "slow"
    with shared_workers(2):
        with pytest.raises(Boom, match="a step fails"):
            concurrently(
                {
                    "slow": lambda: run_sweep(slow, many, directory=out, workers=2, progress=False),
                    "bad": failing,
                },
                parallel=True,
            )
    kept = load_results(out)
    assert len(kept) < len(many)  # cancelled, not computed to the end
    res = run_sweep(slow, many, directory=out, workers=2, progress=False)
    assert res.n_cached == len(kept) and res.n_computed == len(many) - len(kept)


def test_subset_then_full_sweep_and_a_torn_journal_line(tmp_path):
    ref = run_sweep(cheap, POINTS, directory=tmp_path / "ref", workers=1, progress=False)
    work = tmp_path / "work"
    run_sweep(cheap, POINTS[:3], directory=work, workers=1, progress=False)
    with (work / RESULTS_FILE).open("a") as fh:  # a crash in the middle of a write
        fh.write('{"key": "abc", "params": {"x"')
    assert len(load_results(work)) == 3
    with pytest.warns(QuadrupedDynWarning, match="1 of 4 records dropped"):  # and recomputed
        full = run_sweep(cheap, POINTS, directory=work, workers=2, progress=False)
    assert (full.n_cached, full.n_computed) == (3, 7)
    assert (work / SORTED_FILE).read_bytes() == (tmp_path / "ref" / SORTED_FILE).read_bytes()
    assert len(load_results(work)) == 10
    assert json.dumps(full.results) == json.dumps(ref.results)


def test_bad_sweep_inputs(tmp_path):
    import os

    with pytest.raises(InvalidInput, match="workers"):
        run_sweep(cheap, POINTS, directory=tmp_path, workers=0, progress=False)
    too_many = 4 * (os.cpu_count() or 1) + 1
    with pytest.raises(InvalidInput, match=f"workers: {too_many} exceeds the limit"):
        run_sweep(cheap, POINTS, directory=tmp_path, workers=too_many, progress=False)
    with pytest.raises(InvalidInput, match="dict"):
        run_sweep(cheap, [1, 2], directory=tmp_path, workers=1, progress=False)
    with pytest.raises(UnknownGait, match="gallop"):
        walk_grid(["gallop"], [0.8], [0.1])
    with pytest.raises(InvalidInput, match="periods"):
        walk_grid(["trot"], [0.0], [0.1])
    with pytest.raises(InvalidInput, match="strides"):
        walk_grid(["trot"], [0.8], [-0.1])
    with pytest.raises(InvalidInput, match="empty"):
        walk_grid([], [0.8], [0.1])


def test_dask_cluster_gives_the_same_results(tmp_path):
    cloudpickle = pytest.importorskip("cloudpickle")
    from distributed import LocalCluster

    cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import tests
    run_sweep(cheap, POINTS, directory=tmp_path / "ref", workers=1, progress=False)
    with LocalCluster(
        n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        res = run_sweep(
            cheap,
            POINTS,
            directory=tmp_path / "dask",
            scheduler=cluster.scheduler_address,
            progress=False,
        )
    assert res.n_computed == 10
    assert (tmp_path / "dask" / SORTED_FILE).read_bytes() == (
        tmp_path / "ref" / SORTED_FILE
    ).read_bytes()


# ---- walks ---------------------------------------------------------------------------------------


def test_walk_grid_and_walk_point(tmp_path):
    points = walk_grid(["trot"], [0.8], [0.06, 0.9], samples_per_cycle=40)
    assert [p["stride"] for p in points] == [0.06, 0.9]
    assert points[0] == walk_params(
        robot="collie2",
        gait="trot",
        period=0.8,
        stride=0.06,
        samples_per_cycle=40,
        cycles=1,
        mu=0.6,
        objective="joule",
        swing_height=0.03,
    )
    res = run_sweep(walk_point, points, directory=tmp_path, workers=1, progress=False)
    ok, far = res.results
    assert ok["feasible"] and ok["failure"] == ""
    assert ok["speed"] == pytest.approx(0.06 / (0.5 * 0.8), rel=1e-14)
    assert ok["P"] == pytest.approx(ok["E_e"] / (ok["speed"] * 0.8), rel=1e-14)
    assert ok["E_e"] > 0 and ok["E_m"] > 0 and 0 < ok["max_torque_ratio"] <= 1 + 1e-9
    # a 90 cm stride is out of the legs' reach: infeasible, with the reason, no energies
    assert not far["feasible"] and far["failure"]
    assert math.isnan(far["P"])
    # the point function is deterministic: recomputed, the stored result is bitwise the same
    assert json.dumps(walk_point(points[0]), sort_keys=True) == json.dumps(ok, sort_keys=True)


def _walk(**kw) -> dict:
    base = dict(robot="collie2", gait="trot", period=0.8, stride=0.06, samples_per_cycle=24,
                cycles=1, mu=0.6, objective="joule", swing_height=0.03)  # fmt: skip
    return walk_params(**{**base, **kw})


def test_a_point_that_cannot_be_computed_fails_the_sweep_before_any_point(tmp_path):
    from quadruped_dyn.cli import main

    with pytest.raises(UnknownRobot, match="nosuch"):
        walk_grid(["trot"], [0.8], [0.06], robot="nosuch")
    bad_urdf = tmp_path / "broken.urdf"
    bad_urdf.write_text("<robot name='x'><link name='a'>")
    with pytest.raises(InvalidURDF):
        walk_grid(["trot"], [0.8], [0.06], robot=str(bad_urdf))
    with pytest.raises(InvalidInput, match="samples_per_cycle.*limit 10000"):
        walk_grid(["trot"], [0.8], [0.06], samples_per_cycle=100_000)
    # points made by hand, not by walk_params: run_sweep checks each before computing any
    good = _walk()
    hand_made = [
        ({**good, "robot": "nosuch"}, UnknownRobot),
        ({**good, "gait": "gallop"}, UnknownGait),
        ({**good, "cycles": 10**6}, InvalidInput),
        ({**good, "mu": float("inf")}, InvalidInput),
        ({**good, "objective": "speed"}, InvalidInput),
        ({**good, "max_iter": 10**12}, InvalidInput),
        ({k: v for k, v in good.items() if k != "period"}, InvalidInput),
    ]
    for i, (params, error) in enumerate(hand_made):
        directory = tmp_path / f"hand{i}"
        with pytest.raises(error):
            run_sweep(walk_point, [good, params], directory=directory, workers=2, progress=False)
        assert not directory.exists()  # failed before the first point: nothing stored
    # the command line: exit 2, one line, no sweep folder
    out = tmp_path / "cli"
    argv = ["sweep", "--periods", "0.8", "--strides", "0.06", "--out", str(out), "--no-progress"]
    for extra in (["--robot", "nosuch"], ["--robot", str(tmp_path / "missing.urdf")]):
        assert main([*argv, *extra]) == 2
        assert not out.exists()


def test_sweep_of_a_urdf_file_is_keyed_by_its_content(tmp_path, capsys):
    from planners.wholebody import WalkSpec, plan_and_solve
    from quadruped_dyn.data import collie2_urdf_path
    from quadruped_dyn.registry import robot_by_name_or_path
    from quadruped_dyn.solvers import make_solver

    urdf = tmp_path / "mine.urdf"
    text = collie2_urdf_path().read_text()
    urdf.write_text(text)
    (point,) = walk_grid(["trot"], [0.8], [0.06], robot=str(urdf), samples_per_cycle=24)
    assert point["robot"] == str(urdf.resolve())
    assert point["robot_sha256"] == hashlib.sha256(urdf.read_bytes()).hexdigest()
    first = run_sweep(walk_point, [point], directory=tmp_path / "s", workers=1, progress=False)
    # the same walk planned and solved directly on the robot that plan --robot PATH loads
    direct = plan_and_solve(
        robot_by_name_or_path(str(urdf)),
        WalkSpec(gait="trot", period=0.8, stride=0.06, samples_per_cycle=24, cycles=1),
        mu=0.6,
        objective="joule",
        solver=make_solver("proxsuite", max_iter=1000),
    )
    (res,) = first.results
    assert res["feasible"] == direct.summary.feasible
    assert res["n_infeasible"] == direct.summary.n_infeasible
    assert res["max_torque_ratio"] == direct.summary.max_torque_ratio
    # the file changes (a comment: same robot): new keys, so the point is computed again
    urdf.write_text(text.replace("<robot", "<!-- edited -->\n<robot", 1))
    with pytest.raises(InvalidInput, match="changed since the point was made"):
        run_sweep(walk_point, [point], directory=tmp_path / "s", workers=1, progress=False)
    (again,) = walk_grid(["trot"], [0.8], [0.06], robot=str(urdf), samples_per_cycle=24)
    assert point_key(again) != point_key(point)
    second = run_sweep(walk_point, [again], directory=tmp_path / "s", workers=1, progress=False)
    assert (second.n_computed, second.n_cached) == (1, 0)
    assert json.dumps(second.results) == json.dumps(first.results)  # same dynamics, bitwise


def test_check_walk_params_accepts_max_stride_points():
    from quadruped_dyn.analysis.criteria.max_speed import max_stride_params

    check_walk_params(max_stride_params(_walk(), s_max=0.2, tol=0.01))
    with pytest.raises(InvalidInput, match="dict"):
        check_walk_params([1])


# ---- the sweep as a DataFrame --------------------------------------------------------------------


def nested(params: dict) -> dict:
    """Results with a nested dict, a list, NaN, None and a bool (all JSON kinds)."""
    x = params["x"]
    return {"fit": {"a": x / 3.0, "deep": {"b": -x}}, "z": [x, 2 * x], "nan": math.nan,
            "none": None, "ok": x > 4}  # fmt: skip


def same(a, b) -> bool:
    """Equal, NaN equal to NaN and to None (a JSON null in a float column)."""
    missing = (a is None or (isinstance(a, float) and math.isnan(a))) and (
        b is None or (isinstance(b, float) and math.isnan(b))
    )
    return missing or a == b


def test_load_sweep_is_load_results_as_a_table(tmp_path):
    res = run_sweep(nested, POINTS, directory=tmp_path, workers=2, progress=False)
    df = load_sweep(tmp_path)
    stored = load_results(tmp_path)
    assert len(df) == len(stored) == 10
    assert list(df["key"]) == sorted(stored)  # key order, as results.json
    assert list(df.columns) == [  # the journal stores keys sorted (canonical JSON)
        "key", "params.tag", "params.task", "params.x", "result.fit.a", "result.fit.deep.b",
        "result.nan", "result.none", "result.ok", "result.z",
    ]  # fmt: skip
    for _, row in df.iterrows():
        rec = stored[row["key"]]
        assert row["params.x"] == rec["params"]["x"] and row["params.tag"] == "t"
        assert row["result.fit.a"] == rec["result"]["fit"]["a"]  # bitwise: floats round-trip
        assert row["result.fit.deep.b"] == rec["result"]["fit"]["deep"]["b"]
        assert row["result.z"] == rec["result"]["z"]
        assert math.isnan(row["result.nan"]) and same(row["result.none"], None)
        assert row["result.ok"] == rec["result"]["ok"]
    assert df["result.ok"].dtype == bool and df["params.x"].dtype == float
    # a completed sweep's results.json alone gives the same table
    only_sorted = tmp_path / "copy"
    only_sorted.mkdir()
    (only_sorted / SORTED_FILE).write_bytes((tmp_path / SORTED_FILE).read_bytes())
    again = load_sweep(only_sorted)
    assert again.columns.tolist() == df.columns.tolist()
    assert json.dumps(again.to_dict("list"), default=str) == json.dumps(
        df.to_dict("list"), default=str
    )
    assert res.n_computed == 10


def test_load_sweep_of_a_partial_sweep_and_of_no_sweep(tmp_path):
    work = tmp_path / "work"
    with pytest.raises(Boom):
        run_sweep(failing, POINTS, directory=work, workers=1, progress=False)
    with (work / RESULTS_FILE).open("a") as fh:  # and a torn last line
        fh.write('{"key": "abc", "params": {"x"')
    df = load_sweep(work)  # the points finished so far
    assert sorted(df["params.x"]) == [0.0, 1.0, 2.0, 3.0, 4.0]
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / RESULTS_FILE).write_text("")
    assert load_sweep(tmp_path / "empty").shape == (0, 1)  # a sweep that finished no point yet
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("x")
    with pytest.raises(InvalidInput, match="not a sweep folder: it holds neither results.jsonl"):
        load_sweep(tmp_path / "other")
    with pytest.raises(InvalidInput, match="no such sweep folder"):
        load_sweep(tmp_path / "missing")
    with pytest.raises(InvalidInput, match="is a file"):
        load_sweep(tmp_path / "other" / "notes.txt")
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / SORTED_FILE).write_text('[{"key": "x", "params": {}}]')
    with pytest.raises(InvalidInput, match="keys do not match"):
        load_sweep(tmp_path / "bad")
    (tmp_path / "bad" / SORTED_FILE).write_text("{not json")
    with pytest.raises(InvalidInput, match="not a sweep's results"):
        load_sweep(tmp_path / "bad")


def test_load_sweep_of_real_walks(tmp_path):
    """A tiny walk sweep: the table holds every stored value, with units for the walk columns."""
    points = walk_grid(["trot", "pace"], [0.8], [0.06, 0.9], samples_per_cycle=12)
    run_sweep(walk_point, points, directory=tmp_path, workers=1, progress=False)
    df = load_sweep(tmp_path)
    stored = load_results(tmp_path)
    assert len(df) == 4 and set(df["key"]) == set(stored)
    for _, row in df.iterrows():
        rec = stored[row["key"]]
        for name, value in rec["params"].items():
            assert same(row[f"params.{name}"], value), name
        for name, value in rec["result"].items():
            assert same(row[f"result.{name}"], value), name
    feasible = df[df["result.feasible"]]
    assert sorted(feasible["params.gait"]) == ["pace", "trot"]
    assert (feasible["params.stride"] == 0.06).all()
    np.testing.assert_allclose(
        feasible["result.P"],
        feasible["result.E_e"] / (feasible["result.speed"] * feasible["params.period"]),
        rtol=1e-14,
    )  # eq. 22 holds row by row
    assert df.attrs["units"]["result.P"] == "J/m" and df.attrs["units"]["params.period"] == "s"
    assert "params.s_max" not in df.attrs["units"]  # only the columns present
    pivot = df.pivot_table(index="params.gait", columns="params.stride", values="result.P")
    assert (
        pivot.loc["trot", 0.06] == feasible[feasible["params.gait"] == "trot"]["result.P"].iloc[0]
    )


def test_walk_grid_accepts_every_registered_gait():
    from planners.gaits import GAITS

    points = walk_grid(list(GAITS), [0.8], [0.1])
    assert [p["gait"] for p in points] == list(GAITS)


def test_describe_failure_names_the_first_of_tied_violations():
    from planners.wholebody import WalkSummary

    def summary(values):
        fails = tuple(
            {
                "sample": k,
                "t": 0.1 * k,
                "condition": "torque_limit",
                "leg": leg,
                "joint": j,
                "value": val,
            }
            for k, (leg, j, val) in enumerate(values)
        )
        return WalkSummary(False, 40, len(fails), fails, 0.1, 1.2)

    # symmetric legs agree to round-off: the first in sample order, whatever the last bits say
    tied = [("FL", "FL_hip_pitch", 0.0407342851199), ("HR", "HR_hip_pitch", 0.0407342851200)]
    assert describe_failure(summary(tied)) == "torque_limit FL_hip_pitch by 0.0407"
    # a clearly larger violation (1e-4 relative) wins wherever it is
    larger = [("FL", "FL_hip_pitch", 0.0407), ("HR", "HR_hip_pitch", 0.0407 * (1 + 1e-4))]
    assert describe_failure(summary(larger)) == "torque_limit HR_hip_pitch by 0.0407"
    assert describe_failure(WalkSummary(True, 40, 0, (), 0.1, 0.5)) == ""
