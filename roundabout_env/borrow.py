"""Borrowed array views: the same memory without numba's reference counting.

Every numba array carries a pointer to its memory record (``meminfo``), and compiled code
increments and decrements that record's count atomically whenever an array is passed to a
compiled function, copied into another variable or sliced. On a single core these locked
instructions were about half of the time of ``safety.assess`` (a perf profile: 51% of the
samples in ``NRT_incref`` / ``NRT_decref``), because the kernels pass a dozen arrays to
small functions thousands of times per call. A view whose ``meminfo`` is null is never
counted (numba's ``NRT_incref`` returns at once on null; arrays made with ``numba.carray``
are such views).

:func:`borrow` returns that view. It is safe exactly where the borrowed array is an
argument of the compiled function that borrows it: the caller holds its own reference for
the whole call, so the memory outlives every use of the view. A borrowed view must not be
returned, stored in a container that outlives the call, or made of an array the function
allocated itself (numba frees such an array after its last use, which may come before the
view's last use).

With ``NUMBA_DISABLE_JIT=1`` the kernels run as plain Python and :func:`borrow` returns its
argument.
"""

from __future__ import annotations

from typing import Any

from numba import config, types
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array


@intrinsic
def _borrow(typingctx: Any, arr: types.Array) -> Any:
    """View of ``arr`` (same data, shape and strides) with no memory record to count."""
    if not isinstance(arr, types.Array):
        return None

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        src = make_array(arr)(context, builder, value=args[0])
        view = make_array(arr)(context, builder)
        populate_array(view, data=src.data, shape=src.shape, strides=src.strides,
                       itemsize=src.itemsize, meminfo=None, parent=None)
        return view._getvalue()

    return arr(arr), codegen


def _same(arr: Any) -> Any:
    return arr


borrow = _same if config.DISABLE_JIT else _borrow
"""``borrow(arr)``: view of ``arr`` with no memory record to count (module docstring).

Only for arrays that are arguments of the calling compiled function.
"""
