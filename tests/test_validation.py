"""The shared input checks of quadruped_dyn.validation: values returned, errors, messages."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from quadruped_dyn.exceptions import InvalidInput
from quadruped_dyn.validation import (
    array_in_range,
    finite_array,
    finite_real,
    finite_scalar_or_1d,
    finite_vector,
    positive_array,
    positive_real,
    real_in_range,
    real_number,
)

# one message style: "invalid NAME: VALUE; must be ..."
STYLE = re.compile(r"^invalid [\w\[\]' ]+: .+; must be .+$")


def _message(call, *args, **kwargs) -> str:
    with pytest.raises(InvalidInput) as info:
        call(*args, **kwargs)
    text = str(info.value)
    assert STYLE.match(text), text
    assert "\n" not in text
    return text


def test_scalars_return_floats():
    assert finite_real("x", 3) == 3.0 and isinstance(finite_real("x", 3), float)
    assert finite_real("x", np.float32(-1.5)) == -1.5
    assert positive_real("x", 0.0, allow_zero=True) == 0.0
    assert positive_real("x", 2) == 2.0
    assert real_in_range("x", 0.0, 0.0, 1.0) == 0.0
    assert real_in_range("x", 1.0, 0.0, 1.0, high_open=False) == 1.0
    assert real_number("x", 5, minimum=5) == 5.0


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "abc", None, [1.0]])
def test_finite_real_refuses(bad):
    assert "must be a finite real number" in _message(finite_real, "x", bad)


def test_positive_real_bounds_and_unit():
    assert re.search(r"0\.0; must be a positive finite number \(> 0\) \[s\]$",
                     _message(positive_real, "period", 0.0, unit="s"))  # fmt: skip
    assert "(>= 0)" in _message(positive_real, "stride", -1e-300, allow_zero=True)
    assert "nan" in _message(positive_real, "x", math.nan)
    _message(positive_real, "x", math.inf, allow_zero=True)
    _message(positive_real, "x", "fast")


def test_real_in_range_ends():
    for x in (0.0, 1.0, -0.1, math.nan):
        assert "in (0, 1)" in _message(real_in_range, "duty", x, 0.0, 1.0, low_open=True)
    assert "in [0, 1]" in _message(real_in_range, "p", 1.5, 0.0, 1.0, high_open=False)


def test_real_number_minimum():
    assert "must be > 0" in _message(real_number, "x", 0.0, minimum=0.0, strict=True)
    assert "must be >= 1" in _message(real_number, "x", 0.5, minimum=1.0)
    assert "must be finite" in _message(real_number, "x", math.inf)


def test_arrays():
    arr = finite_vector("q", [1, 2, 3], 3)
    assert arr.dtype == np.float64 and arr.flags.c_contiguous
    np.testing.assert_array_equal(arr, [1.0, 2.0, 3.0])
    col = np.arange(12.0).reshape(4, 3)[:, 1]  # a non-contiguous view
    assert finite_vector("q", col, 4).flags.c_contiguous
    assert finite_array("A", np.zeros((2, 5)), (2, None)).shape == (2, 5)
    assert finite_array("A", 1.0).shape == ()
    assert "shape (2,); must be shape (3,)" in _message(finite_vector, "p0", [1.0, 2.0], 3)
    assert "must be shape (n, 3)" in _message(finite_array, "P", np.zeros((2, 2)), (None, 3))
    assert "non-finite values at indices [1]" in _message(finite_vector, "v", [0, np.nan, 0], 3)
    assert "[[0, 1]]" in _message(finite_array, "M", [[0.0, np.inf]])
    assert "dtype <U1" in _message(finite_vector, "v", ["a", "b"], 2)
    assert "dtype bool" in _message(finite_vector, "v", [True, False], 2)
    assert "not an array" in _message(finite_array, "v", [[1.0], [1.0, 2.0]])


def test_value_arrays():
    np.testing.assert_array_equal(positive_array("w", [0.0, 1.0], allow_zero=True), [0.0, 1.0])
    assert "> 0" in _message(positive_array, "w", [0.0, 1.0])
    np.testing.assert_array_equal(
        array_in_range("a", [0.25, 0.5], 0.0, 1.0, low_open=True), [0.25, 0.5]
    )
    assert "in (0, 1)" in _message(array_in_range, "a", [0.5, 1.0], 0.0, 1.0, low_open=True)
    assert "non-finite" in _message(array_in_range, "a", [np.nan], 0.0, 1.0)


def test_scalar_or_1d():
    assert finite_scalar_or_1d("t", 0.5).shape == ()
    assert finite_scalar_or_1d("t", [0.0, 0.1]).shape == (2,)
    assert "shape (2, 2); must be a scalar or a 1-D array [s]" in _message(
        finite_scalar_or_1d, "t", np.zeros((2, 2)), unit="s"
    )
    assert "non-finite" in _message(finite_scalar_or_1d, "t", [0.0, np.inf])
    assert "real numbers" in _message(finite_scalar_or_1d, "t", "soon")


def _errors():
    import quadruped_dyn.exceptions as ex

    made = [
        ex.InvalidInput("stride", "1e9; must be <= 2 m"),
        ex.InvalidURDF("robot.urdf", "no links"),
        ex.InvalidMJCF("robot.xml", "no bodies"),
        ex.UnknownName("x", ["a", "b"]),
        ex.UnknownFrame("foot", ["FR_foot"]),
        ex.UnknownLeg("XX", ["FR", "FL"]),
        ex.UnknownJoint("j", ["FR_knee"]),
        ex.UnknownGait("gallop", ["trot", "pace"]),
        ex.UnknownMetaKey("k", ["robot"]),
        ex.UnknownRobot("spot", ["collie2"]),
        ex.SingularConfiguration("FR", 1e-9, "knee straight"),
        ex.UnreachableTarget("FR", 0.25, [0.1, 0.0, -0.5], "beyond the leg's reach"),
        ex.InfeasibleContact(3, "friction", "FR", 0.12),
        ex.SolverError("did not converge"),
        ex.WriteFailed("out/report.json", "No space left on device"),
        ex.ClusterFailed("tcp://h:1", "lost during the sweep"),
        ex.QuadrupedDynError("plain"),
    ]
    classes = {
        c for c in vars(ex).values() if isinstance(c, type) and issubclass(c, ex.QuadrupedDynError)
    }
    assert classes == {type(e) for e in made}, "every project error is in the list"
    return made


def test_project_errors_pickle_with_their_message_and_attributes():
    """A worker's error reaches the sweep as itself. Before, unpickling called the subclasses'
    __init__ with the message alone (TypeError), which broke the process pool: a sweep whose
    point raised InvalidInput in a worker ended in BrokenProcessPool."""
    import pickle

    for exc in _errors():
        back = pickle.loads(pickle.dumps(exc))
        assert type(back) is type(exc)
        assert str(back) == str(exc) and back.args == exc.args
        assert vars(back) == vars(exc)
