"""Evaluating CasADi Functions straight into NumPy arrays, through buffers kept per thread."""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np

__all__ = ["BLOCK", "GridFunction", "block", "call"]

#: Points per call of a compiled block function (see :func:`block`).
BLOCK = 128


def block(f: ca.Function) -> ca.Function:
    """``f(t, s, c...)`` evaluated at :data:`BLOCK` points per call, as a Function of its own
    (``<name>_block``), so that compiled code loops over the points itself. Inputs after the
    second are the same at every point."""
    reduce_in = [False, False] + [True] * (f.n_in() - 2)
    m = f.map(BLOCK, reduce_in, [False] * f.n_out())
    mi = m.mx_in()
    return ca.Function(f"{f.name()}_block", mi, m.call(mi), f.name_in(), f.name_out())


class GridFunction:
    """A point function ``f(t, s, c...) -> y`` evaluated on a whole grid at once.

    With a compiled block function (:func:`block`) the grid is padded to whole blocks and the
    blocks are mapped; otherwise ``f`` itself is mapped over the points. Mapped functions are
    kept per grid size (the last few).
    """

    def __init__(self, f: ca.Function, blocked: ca.Function | None = None) -> None:
        self.f, self.blocked = f, blocked
        self.n_out = f.size1_out(0)
        self._maps: dict[int, ca.Function] = {}

    def _mapped(self, N: int) -> ca.Function:
        m = self._maps.get(N)
        if m is None:
            if len(self._maps) >= 8:
                self._maps.pop(next(iter(self._maps)))
            reduce_in = [False, False] + [True] * (self.f.n_in() - 2)
            if self.blocked is not None:
                m = self.blocked.map(-(-N // BLOCK), reduce_in, [False])
            else:
                m = self.f.map(N, reduce_in, [False])
            self._maps[N] = m
        return m

    def __call__(self, time: np.ndarray, states: np.ndarray, *consts) -> np.ndarray:
        """``(n_out, N)``: the outputs at every grid point (columns)."""
        time = np.ascontiguousarray(time, dtype=float).ravel()
        S = np.asfortranarray(states, dtype=float)
        N = time.size
        if self.blocked is not None and N % BLOCK:
            pad = BLOCK - N % BLOCK
            time = np.concatenate([time, np.full(pad, time[-1])])
            S = np.asfortranarray(np.hstack([S, np.repeat(S[:, -1:], pad, axis=1)]))
        out = np.empty((time.size, self.n_out))  # column-major (n_out, N)
        args = [time, S.ravel(order="F")] + [np.ascontiguousarray(c, dtype=float).ravel()
                                             for c in consts]
        call(self._mapped(N), args, [out.reshape(-1)])
        return out[:N].T


def call(f: ca.Function, args: list, results: list):
    """Evaluate ``f`` on contiguous float arrays, writing its results into ``results``.

    Give every input that has entries (``None`` only for empty ones, such as an integrator's
    ``z0``). The CasADi buffer of ``f`` is made once per thread and kept, so that a call costs
    no allocation. Returns the buffer, whose ``stats()`` hold an integrator's statistics even
    when the call raised ``RuntimeError``.
    """
    buffers = getattr(f, "_rabc_buffers", None)
    if buffers is None:
        buffers = f._rabc_buffers = {}
    tid = threading.get_ident()
    if tid not in buffers:
        buffers[tid] = f.buffer()
    buf, evaluate = buffers[tid]
    for k, a in enumerate(args):
        if a is not None:
            buf.set_arg(k, memoryview(a))
    for k, a in enumerate(results):
        buf.set_res(k, memoryview(a))
    try:
        evaluate()
    except RuntimeError as exc:
        exc.buffer = buf
        raise
    return buf
