"""standstill's bad-input errors have python-control's exception types where python-control
raises them, without standstill importing or needing python-control.

The oracle is python-control itself: every call below is made on both packages, and
python-control must raise the class the test expects of standstill."""

import pickle
import subprocess
import sys
import textwrap

import control as ct
import numpy as np
import pytest

import standstill as ss

from conftest import REPO

A = np.array([[1.0, 2.0], [3.0, 4.0]])
B = np.array([[1.0, 0.0], [0.0, 1.0]])
Q = np.array([[2.0, 1.0], [1.0, 2.0]])
R = Q
P = np.array([-1.0, -2.0])
A_WIDE = np.array([[1.0, 0.0, 0.0], [-1.0, -1.0, 0.0]])
Q_WIDE = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 0.0]])
B_TALL = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
NONSYMMETRIC = np.array([[2.0, 1.0], [-1.0, 2.0]])
A_DT = np.array([[0.9, 0.1], [0.0, 0.8]])

# (name, call with the package as argument, python-control's class, standstill's class)
CASES = [
    ("care: A not square", lambda p: p.care(A_WIDE, B, Q), ct.ControlDimension, ss.DimensionError),
    ("care: Q of the wrong shape", lambda p: p.care(A, B, Q_WIDE), ct.ControlDimension, ss.DimensionError),
    ("care: B of the wrong shape", lambda p: p.care(A, B_TALL, Q), ct.ControlDimension, ss.DimensionError),
    ("dare: R of the wrong shape", lambda p: p.dare(A, B, Q, np.eye(3)), ct.ControlDimension, ss.DimensionError),
    ("lqr: B does not match A", lambda p: p.lqr(A, B_TALL, Q, R), ct.ControlDimension, ss.DimensionError),
    ("dlqr: B does not match A", lambda p: p.dlqr(A_DT, B_TALL, Q, R), ct.ControlDimension, ss.DimensionError),
    ("place: A not square", lambda p: p.place(A[1:, :], B, P), ct.ControlDimension, ss.DimensionError),
    ("place: B does not match A", lambda p: p.place(A, B[1:, :], P), ct.ControlDimension, ss.DimensionError),
    ("care: Q not symmetric", lambda p: p.care(A, B, NONSYMMETRIC), ct.ControlArgument, ss.ArgumentError),
    ("dare: R not symmetric", lambda p: p.dare(A_DT, B, Q, NONSYMMETRIC), ct.ControlArgument, ss.ArgumentError),
    ("dlqr of a continuous-time system", lambda p: p.dlqr(ct.ss(A, B, np.eye(2), 0), Q, R), ct.ControlArgument, ss.ArgumentError),
]


@pytest.mark.parametrize("name,call,control_class,our_class", CASES, ids=[c[0] for c in CASES])
def test_python_control_raises_that_class_and_so_does_standstill(name, call, control_class, our_class):
    with pytest.raises(control_class):
        call(ct)
    with pytest.raises(control_class) as info:
        call(ss)
    assert isinstance(info.value, our_class), type(info.value).__mro__
    # Everything that was a ValueError still is one, and no solver failure.
    assert isinstance(info.value, ValueError)
    assert not isinstance(info.value, ss.SolverError)


def test_dlqr_with_mismatched_a_and_b():
    with pytest.raises(ct.ControlDimension, match=r"B must have shape \(2, m\)"):
        ss.dlqr(A_DT, np.ones((3, 1)), Q, 1.0)
    with pytest.raises(ValueError, match=r"B must have shape \(2, m\)"):
        ss.dlqr(A_DT, np.ones((3, 1)), Q, 1.0)


def test_an_unknown_name_is_a_control_argument():
    with pytest.raises(ct.ControlArgument, match="unknown preset"):
        ss.model("no-such-bike")
    with pytest.raises(ValueError, match="unknown preset"):
        ss.model("no-such-bike")
    # python-control's ControlArgument is a TypeError: so is the error while it is imported.
    with pytest.raises(TypeError, match="unknown preset"):
        ss.model("no-such-bike")


@pytest.mark.parametrize("call,match", [
    (lambda: ss.lqr([[np.nan, 0], [0, 1]], B[:, :1], Q, 1.0), "must be finite"),
    (lambda: ss.lqr(A + 1j, B, Q, R), "must hold real numbers"),
    (lambda: ss.lqr(A, B[:, :1], Q, -1.0), "not positive definite"),
])
def test_other_bad_input_stays_a_plain_value_error(call, match):
    with pytest.raises(ValueError, match=match) as info:
        call()
    assert not isinstance(info.value, (ct.ControlDimension, ct.ControlArgument))
    assert not isinstance(info.value, (ss.DimensionError, ss.ArgumentError))


def test_solver_errors_are_not_python_control_argument_errors():
    with pytest.raises(ss.SolverError) as info:
        ss.dare(np.diag([2.0, 0.5]), [[0.0], [1.0]], np.eye(2), 1.0)
    assert not isinstance(info.value, (ct.ControlDimension, ct.ControlArgument))


def test_the_public_classes():
    for cls in (ss.DimensionError, ss.ArgumentError):
        assert issubclass(cls, ValueError)
        assert cls.__module__ == "standstill"
        assert cls.__doc__
    # The classes themselves do not depend on python-control; the raised instances do.
    assert not issubclass(ss.DimensionError, ct.ControlDimension)
    assert not issubclass(ss.ArgumentError, ct.ControlArgument)
    with pytest.raises(ss.DimensionError) as info:
        ss.expm(np.ones((2, 3)))
    assert type(info.value).__name__ == "DimensionError"
    assert "standstill.DimensionError" in repr(type(info.value))


def test_a_pickled_error_keeps_its_types():
    with pytest.raises(ss.DimensionError) as info:
        ss.expm(np.ones((2, 3)))
    copy = pickle.loads(pickle.dumps(info.value))
    assert isinstance(copy, ss.DimensionError) and isinstance(copy, ct.ControlDimension)
    assert copy.args == info.value.args


def run_python(code, env_extra=None):
    """Runs `code` in a fresh interpreter of this venv (from the repository root, so the
    package that is imported is the installed one, not python/ in the tree)."""
    result = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        cwd=REPO / "tests", capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_without_python_control_the_errors_are_plain_value_errors():
    out = run_python("""
        import sys
        sys.modules["control"] = None  # `import control` now raises ImportError
        import numpy as np
        import standstill as ss
        try:
            import control
        except ImportError:
            pass
        else:
            raise AssertionError("control is still importable")
        for call, cls in [
            (lambda: ss.dlqr(np.eye(2), np.ones((3, 1)), np.eye(2), 1.0), ss.DimensionError),
            (lambda: ss.model("no-such-bike"), ss.ArgumentError),
        ]:
            try:
                call()
            except ValueError as e:
                assert type(e) is cls, type(e).__mro__
                assert type(e).__mro__ == (cls, ValueError, Exception, BaseException, object)
                assert not isinstance(e, TypeError)
            else:
                raise AssertionError("no error")
        print("ok")
    """)
    assert out.strip() == "ok"


def test_standstill_never_imports_python_control():
    out = run_python("""
        import sys
        import numpy as np
        import standstill as ss
        assert "control" not in sys.modules
        try:
            ss.dlqr(np.eye(2), np.ones((3, 1)), np.eye(2), 1.0)
        except ss.DimensionError:
            pass
        assert "control" not in sys.modules, "an error imported python-control"
        # Imported afterwards, python-control's classes apply from the next error on.
        import control
        try:
            ss.dlqr(np.eye(2), np.ones((3, 1)), np.eye(2), 1.0)
        except control.ControlDimension:
            print("ok")
    """)
    assert out.strip() == "ok"
