"""Evaluating CasADi Functions straight into NumPy arrays, through buffers kept per thread."""

from __future__ import annotations

import threading

import casadi as ca
import numpy as np

__all__ = ["BLOCK", "EvaluationError", "Evaluator", "GridFunction", "block"]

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
        self._maps: dict[int, Evaluator] = {}

    def _mapped(self, N: int) -> Evaluator:
        m = self._maps.get(N)
        if m is None:
            if len(self._maps) >= 8:
                self._maps.pop(next(iter(self._maps)))
            reduce_in = [False, False] + [True] * (self.f.n_in() - 2)
            if self.blocked is not None:
                m = self.blocked.map(-(-N // BLOCK), reduce_in, [False])
            else:
                m = self.f.map(N, reduce_in, [False])
            m = self._maps[N] = Evaluator(m)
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
        self._mapped(N)(args, [out.reshape(-1)])
        return out[:N].T


class EvaluationError(RuntimeError):
    """An evaluation that CasADi refused, with the buffer it ran in.

    ``buffer.stats()`` holds an integrator's statistics up to the failure; the message is
    CasADi's.
    """

    def __init__(self, message: str, buffer) -> None:
        super().__init__(message)
        self.buffer = buffer


class Evaluator:
    """A CasADi Function evaluated on contiguous float arrays, writing into the caller's.

    The CasADi buffer of :attr:`function` is made once per thread and kept, so that a call
    costs no allocation. Keep the evaluator as long as the Function is called.
    """

    def __init__(self, function: ca.Function) -> None:
        self.function = function
        self._local = threading.local()

    def __call__(self, args: list, results: list):
        """Evaluate with ``args`` as inputs, writing the outputs into ``results``.

        Give every input that has entries (``None`` only for empty ones, such as an
        integrator's ``z0``). Returns the buffer, whose ``stats()`` hold an integrator's
        statistics; a failure raises :class:`EvaluationError`, which carries the buffer too.
        """
        held = getattr(self._local, "buffer", None)
        if held is None:
            held = self._local.buffer = self.function.buffer()
        buf, evaluate = held
        for k, a in enumerate(args):
            if a is not None:
                buf.set_arg(k, memoryview(a))
        for k, a in enumerate(results):
            buf.set_res(k, memoryview(a))
        try:
            evaluate()
        except RuntimeError as exc:
            raise EvaluationError(str(exc), buf) from exc
        return buf
