import json
import os
import subprocess
import sys

import numpy as np
from numba import njit

from roundabout_env.borrow import borrow
from roundabout_env.safety import assess
from roundabout_env.scenarios import initial_state, make_params


@njit(cache=False)
def _write_through_borrowed(a: np.ndarray, value: float) -> tuple:
    view = borrow(a)
    view[:, :] = value
    return view.shape, view.strides, view.ctypes.data == a.ctypes.data, view.sum()


def test_borrowed_view_is_the_same_memory():
    """A borrowed view of a strided slice has its shape and strides, and writes land in it."""
    base = np.zeros((6, 8))
    sliced = base[1:5, ::2]
    shape, strides, same_data, total = _write_through_borrowed(sliced, 2.5)
    assert shape == (4, 4) and strides == sliced.strides and same_data
    assert total == 2.5 * 16
    assert np.count_nonzero(base) == 16 and np.all(base[1:5, ::2] == 2.5)


@njit(cache=False)
def _borrow_pair(a: np.ndarray, b: np.ndarray) -> float:
    va, vb = borrow((a, b))
    va[0] = 1.0
    vb[1, 1] = 2
    return va.sum() + vb.sum()


def test_borrowed_tuple_of_arrays():
    """A tuple of arrays of different types gives a tuple of views of each."""
    a = np.zeros(3)
    b = np.zeros((2, 2), dtype=np.int64)
    assert _borrow_pair(a, b) == 3.0
    assert a[0] == 1.0 and b[1, 1] == 2


_PURE_PYTHON_ASSESS = """
import json, numpy as np
from roundabout_env.safety import assess
from roundabout_env.scenarios import initial_state, make_params
params = make_params("case2")
state = initial_state(params, np.random.default_rng(5))
report = assess(state, params)
print(json.dumps(report.pair_values.tolist()))
"""


def test_assess_runs_as_plain_python():
    """With ``NUMBA_DISABLE_JIT=1`` ``borrow`` is the identity and ``assess`` gives the
    compiled result."""
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", _PURE_PYTHON_ASSESS], env=env, check=True,
                         capture_output=True, text=True, timeout=600)
    pure = np.array(json.loads(out.stdout))
    params = make_params("case2")
    compiled = assess(initial_state(params, np.random.default_rng(5)), params).pair_values
    assert pure.shape == compiled.shape and pure.shape[1] > 0
    np.testing.assert_allclose(pure, compiled, rtol=1e-9, atol=1e-12)
