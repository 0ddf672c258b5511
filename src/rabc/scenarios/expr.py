"""Safe parsing of user expressions (scenario files) into CasADi expressions.

An expression is plain arithmetic: numbers, the names it is allowed to use (states, ``t``,
declared constants, ``pi``), ``+ - * /``, powers written ``**`` or ``^``, parentheses, and calls
to a fixed set of elementary functions. The text is parsed by :func:`ast.parse` and every node
of the tree is checked against that whitelist; anything else (attribute access, subscripts,
strings, lambdas, comprehensions, keyword arguments, double-underscore names, …) is refused with
the line, the column and the reason. User text is never passed to ``eval``: the checked tree is
walked and each node is mapped to a CasADi operation.

Examples
--------
>>> import casadi as ca
>>> e = parse("atan(sin(t)) * (1 - exp(-0.01*t^3))", ["t"])
>>> sorted(e.names)
['t']
>>> t = ca.SX.sym("t")
>>> f = ca.Function("f", [t], [e({"t": t})])
>>> float(f(0.5)) == math.atan(math.sin(0.5)) * (1 - math.exp(-0.01 * 0.5**3))
True
>>> parse("().__class__", ["t"])
Traceback (most recent call last):
...
rabc.scenarios.expr.ExpressionError: 1:1: attribute access ('.__class__') is not allowed
"""

from __future__ import annotations

import ast
import difflib
import io
import math
import re
import tokenize
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

import casadi as ca

__all__ = [
    "CONSTANTS",
    "FUNCTIONS",
    "MAX_EXPONENT",
    "MAX_LENGTH",
    "Expression",
    "ExpressionError",
    "parse",
]

#: Longest accepted expression, in characters.
MAX_LENGTH = 10_000

#: Deepest accepted nesting of operations (a longer chain is refused, never a RecursionError).
MAX_DEPTH = 500

#: Largest magnitude of a constant exponent of a variable: beyond it ``x**p`` is not a finite
#: double for any ``|x| >= 2`` (``|x| <= 1/2`` for a negative exponent).
MAX_EXPONENT = 1024.0


def _fold(op: Callable) -> Callable:
    def f(*args):
        out = args[0]
        for a in args[1:]:
            out = op(out, a)
        return out

    return f


#: The whitelisted functions: name -> (CasADi operation, minimum and maximum argument count).
FUNCTIONS: dict[str, tuple[Callable, int, int | None]] = {
    "sin": (ca.sin, 1, 1),
    "cos": (ca.cos, 1, 1),
    "tan": (ca.tan, 1, 1),
    "exp": (ca.exp, 1, 1),
    "log": (ca.log, 1, 1),
    "sqrt": (ca.sqrt, 1, 1),
    "atan": (ca.atan, 1, 1),
    "tanh": (ca.tanh, 1, 1),
    "sinh": (ca.sinh, 1, 1),
    "cosh": (ca.cosh, 1, 1),
    "abs": (ca.fabs, 1, 1),
    "min": (_fold(ca.fmin), 2, None),
    "max": (_fold(ca.fmax), 2, None),
}

#: Names every expression may use.
CONSTANTS: dict[str, float] = {"pi": math.pi}

_BINOPS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_UNARY = {ast.USub: "-", ast.UAdd: "+"}
_OTHER_OPS = {ast.Mod: "%", ast.FloorDiv: "//", ast.MatMult: "@", ast.BitXor: "^",
              ast.BitOr: "|", ast.BitAnd: "&", ast.LShift: "<<", ast.RShift: ">>",
              ast.Invert: "~", ast.Not: "not"}
_REASONS = {
    ast.Attribute: None,  # built from the node
    ast.Subscript: "subscripts ('[...]') are not allowed",
    ast.Lambda: "lambda functions are not allowed",
    ast.ListComp: "comprehensions are not allowed",
    ast.SetComp: "comprehensions are not allowed",
    ast.DictComp: "comprehensions are not allowed",
    ast.GeneratorExp: "comprehensions are not allowed",
    ast.Compare: "comparisons are not allowed",
    ast.BoolOp: "'and' / 'or' are not allowed",
    ast.IfExp: "conditional expressions ('if ... else') are not allowed",
    ast.NamedExpr: "assignments (':=') are not allowed",
    ast.Tuple: "tuples are not allowed",
    ast.List: "lists are not allowed",
    ast.Set: "sets are not allowed",
    ast.Dict: "dictionaries are not allowed",
    ast.JoinedStr: "strings are not allowed",
    ast.FormattedValue: "strings are not allowed",
    ast.Starred: "'*' unpacking is not allowed",
    ast.Await: "'await' is not allowed",
    ast.Yield: "'yield' is not allowed",
    ast.YieldFrom: "'yield' is not allowed",
    ast.Slice: "slices are not allowed",
}


class ExpressionError(ValueError):
    """An expression was refused. ``line`` and ``col`` (1-based) point into its text."""

    def __init__(self, reason: str, line: int = 1, col: int = 1) -> None:
        self.reason, self.line, self.col = reason, int(line), int(col)
        super().__init__(f"{self.line}:{self.col}: {reason}")


@dataclass(frozen=True)
class Expression:
    """A checked expression; call it with a mapping of names to values (symbols or numbers).

    Attributes
    ----------
    text : str
        The source text.
    names : frozenset of str
        The names the expression uses (without ``pi``).
    """

    text: str
    names: frozenset[str]
    _tree: ast.AST = field(repr=False, compare=False)
    _pos: Callable[[ast.AST], tuple[int, int]] = field(repr=False, compare=False)

    @property
    def is_constant(self) -> bool:
        """``True`` when the expression uses no name (other than ``pi``)."""
        return not self.names

    def __call__(self, env: Mapping[str, object] | None = None):
        """Evaluate with ``env`` (name -> CasADi symbol or number); returns the value.

        Raises :class:`ExpressionError` for a numeric failure of constant parts (a division by
        zero, an overflow), naming the position.
        """
        env = {**CONSTANTS, **(env or {})}
        missing = sorted(self.names - set(env))
        if missing:
            raise ExpressionError(f"no value given for {', '.join(missing)}")
        out: list = []
        stack: list[tuple[ast.AST, bool]] = [(self._tree, False)]
        while stack:  # post-order walk with an explicit stack: no recursion
            node, ready = stack.pop()
            kids = _children(node)
            if not ready and kids:
                stack.append((node, True))
                stack.extend((k, False) for k in reversed(kids))
                continue
            args = [out.pop() for _ in kids][::-1]
            try:
                out.append(_apply(node, args, env))
            except (ZeroDivisionError, OverflowError, ValueError, TypeError) as exc:
                what = "division by zero" if isinstance(exc, ZeroDivisionError) else (
                    "a number too large" if isinstance(exc, OverflowError) else str(exc))
                raise ExpressionError(f"cannot evaluate: {what}", *self._pos(node)) from None
        return out[0]


def _children(node: ast.AST) -> list[ast.AST]:
    if isinstance(node, ast.BinOp):
        return [node.left, node.right]
    if isinstance(node, ast.UnaryOp):
        return [node.operand]
    if isinstance(node, ast.Call):
        return list(node.args)
    return []


def _apply(node: ast.AST, args: list, env: Mapping[str, object]):
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return env[node.id]
    if isinstance(node, ast.UnaryOp):
        return -args[0] if isinstance(node.op, ast.USub) else +args[0]
    if isinstance(node, ast.BinOp):
        a, b = args
        op = type(node.op)
        if op is ast.Add:
            return a + b
        if op is ast.Sub:
            return a - b
        if op is ast.Mult:
            return a * b
        if op is ast.Div:
            return a / b
        if isinstance(a, float) and isinstance(b, float) and a < 0 and not b.is_integer():
            raise ValueError("a negative number to a fractional power")
        if isinstance(b, float) and not isinstance(a, float) and abs(b) > MAX_EXPONENT:
            raise ValueError(f"the exponent {b:g} is too large: the power is not finite once "
                             f"the base is {'>= 2' if b > 0 else '<= 1/2'} in magnitude "
                             f"(exponents of a variable are limited to ±{MAX_EXPONENT:g})")
        return a**b
    if isinstance(node, ast.Call):
        fn = FUNCTIONS[node.func.id][0]
        value = fn(*args)
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"the value of {node.func.id}(...) is not finite")
        return value
    raise TypeError(f"unexpected node {type(node).__name__}")  # unreachable after checking


def _closest(name: str, choices: Iterable[str]) -> str:
    best = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {best[0]!r}?" if best else ""


def _snippet(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def parse(text: str, names: Iterable[str] = (), *, what: str = "expression") -> Expression:
    """Check ``text`` and return an :class:`Expression`.

    Parameters
    ----------
    text : str
        The expression. ``^`` is a power, like ``**``.
    names : iterable of str
        The names it may use besides ``pi`` (states, ``t``, constants, …).
    what : str
        How the expression is called in messages ("regressor", "reference", …).

    Raises
    ------
    ExpressionError
        With the 1-based line and column inside ``text`` and the reason.

    Examples
    --------
    >>> parse("2 ^ 3 * x", ["x"])({"x": 1.0})
    8.0
    >>> parse("sin(y)", ["x"])
    Traceback (most recent call last):
    ...
    rabc.scenarios.expr.ExpressionError: 1:5: unknown name 'y' (this expression may use x, pi)
    """
    if not isinstance(text, str):
        raise ExpressionError(f"{what} must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(
            f"{what} is {len(text):,} characters long; the limit is {MAX_LENGTH:,}")
    if not text.strip():
        raise ExpressionError(f"{what} is empty")
    if "\x00" in text:
        raise ExpressionError(f"{what} contains a NUL character", 1, text.index("\x00") + 1)
    allowed = set(names)
    # Python reads a lone '\r' (and '\r\n') as a line break: so do the positions
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    source, unmap = _prepare(text)
    try:
        tree = ast.parse(source, mode="eval")
    except SyntaxError as exc:
        line, col = unmap(exc.lineno or 1, (exc.offset or 1) - 1)
        msg = "" if exc.msg == "invalid syntax" else f" ({exc.msg})"
        raise ExpressionError(f"invalid syntax{msg}", line, col) from None
    except (RecursionError, MemoryError):
        raise ExpressionError(_too_deep(source, what)) from None

    lines = source.split("\n")

    def pos(node: ast.AST) -> tuple[int, int]:
        ln = getattr(node, "lineno", 1)
        cb = getattr(node, "col_offset", 0)
        col = len(lines[ln - 1].encode("utf-8")[:cb].decode("utf-8", "replace"))
        return unmap(ln, col)

    problems: list[tuple] = []
    used: set[str] = set()
    depth = {id(tree.body): 1}
    callee: set[int] = set()  # the Name nodes of called functions, judged with their Call
    for node in ast.walk(tree.body):  # breadth first, iterative
        d = depth.get(id(node), 1)
        if d > MAX_DEPTH:
            raise ExpressionError(
                f"{what} is nested too deeply (more than {MAX_DEPTH} levels)", *pos(node))
        for k in ast.iter_child_nodes(node):
            depth[id(k)] = d if _chained(node, k) else d + 1
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            callee.add(id(node.func))
        if id(node) in callee and "__" not in node.id:
            continue
        reason = _check(node, allowed, used, source)
        if reason:
            hostile = isinstance(node, ast.Name) and "__" in node.id
            where = (getattr(node, "lineno", 1), getattr(node, "col_offset", 0))
            problems.append((0 if hostile else 1, where, d, reason, len(problems), node))
    if problems:  # the first in the text; a '__' name before anything else
        *_, reason, _, node = min(problems)
        raise ExpressionError(reason, *pos(node))
    expr = Expression(text=text, names=frozenset(used), _tree=tree.body, _pos=pos)
    if expr.is_constant:
        value = expr({})  # evaluates numbers only; reports a division by zero and the like
        if not math.isfinite(float(value)):
            raise ExpressionError(f"{what} is not a finite number")
    return expr


def _too_deep(source: str, what: str) -> str:
    """Why Python's parser gave up: parentheses or signs nested too deeply, or one long
    chain of terms."""
    depth = top = 0
    for c in source:
        depth += (c == "(") - (c == ")")
        top = max(top, depth)
    if top > MAX_DEPTH or re.search(rf"(?:[-+~]\s*){{{MAX_DEPTH}}}", source):
        return f"{what} is nested too deeply (more than {MAX_DEPTH} levels)"
    return (f"{what} has more terms in one sum or product than Python's parser takes (about "
            "2 900 at its default recursion limit): group them with parentheses, e.g. "
            "(a + b + …) + (c + d + …)")


_FAMILIES = ((ast.Add, ast.Sub), (ast.Mult, ast.Div))


def _chained(node: ast.AST, child: ast.AST) -> bool:
    """``child`` is the left operand of ``node`` in a chain of one operator family
    (``a + b - c + …``, ``a * b / c …``): a flat sum is one level deep, not one per term."""
    if not (isinstance(node, ast.BinOp) and isinstance(child, ast.BinOp)
            and child is node.left):
        return False
    return any(isinstance(node.op, f) and isinstance(child.op, f) for f in _FAMILIES)


def _check(node: ast.AST, allowed: set[str], used: set[str], source: str) -> str | None:
    """The reason ``node`` is refused, or ``None``."""
    if isinstance(node, (ast.operator, ast.unaryop, ast.expr_context, ast.keyword,
                         ast.boolop, ast.cmpop, ast.comprehension, ast.arguments, ast.arg)):
        if isinstance(node, ast.keyword):
            return (f"keyword arguments ('{node.arg}=') are not allowed" if node.arg
                    else "'**' unpacking is not allowed")
        return None  # judged with their parent node
    if isinstance(node, ast.Constant):
        v = node.value
        if isinstance(v, bool) or v is None or v is Ellipsis:
            return f"{v!r} is not a number"
        if isinstance(v, (str, bytes)):
            return "strings are not allowed"
        if isinstance(v, complex):
            return "complex numbers are not allowed"
        try:
            ok = math.isfinite(float(v))
        except OverflowError:
            ok = False
        if ok:
            return None
        text = ast.get_source_segment(source, node) or str(v)  # (only for a refusal: slow)
        return f"the number {_snippet(text, 20)} is too large"
    if isinstance(node, ast.Name):
        nm = node.id
        if "__" in nm:
            return f"the name {nm!r} is not allowed (names with '__' are never allowed)"
        if nm in allowed:
            used.add(nm)
            return None
        if nm in CONSTANTS:
            return None
        if nm in FUNCTIONS:
            return f"{nm!r} is a function; call it as {nm}(...)"
        known = sorted(allowed) + sorted(CONSTANTS)
        return (f"unknown name {nm!r} (this expression may use {', '.join(known)})"
                + _closest(nm, known))
    if isinstance(node, ast.BinOp):
        op = type(node.op)
        if op in _BINOPS:
            return None
        return f"operator '{_OTHER_OPS.get(op, op.__name__)}' is not allowed"
    if isinstance(node, ast.UnaryOp):
        op = type(node.op)
        if op in _UNARY:
            return None
        return f"operator '{_OTHER_OPS.get(op, op.__name__)}' is not allowed"
    if isinstance(node, ast.Call):
        f = node.func
        if not isinstance(f, ast.Name):
            return ("only calls to " + ", ".join(FUNCTIONS) + " are allowed"
                    if not isinstance(f, ast.Attribute) else None)
        if "__" in f.id:
            return None  # the Name node reports it
        if f.id not in FUNCTIONS:
            if f.id in allowed or f.id in CONSTANTS:
                return f"{f.id!r} is not a function"
            return (f"unknown function {f.id!r} (allowed: {', '.join(FUNCTIONS)})"
                    + _closest(f.id, FUNCTIONS))
        if node.keywords:
            return None  # the keyword node reports it
        if any(isinstance(a, ast.Starred) for a in node.args):
            return None  # the Starred node reports it
        _, lo, hi = FUNCTIONS[f.id]
        n = len(node.args)
        if n < lo or (hi is not None and n > hi):
            want = f"{lo}" if lo == hi else f"at least {lo}"
            return f"{f.id}() takes {want} argument{'s' if lo != 1 else ''}, got {n}"
        return None
    if isinstance(node, ast.Attribute):
        return f"attribute access ('.{node.attr}') is not allowed"
    reason = _REASONS.get(type(node))
    return reason or f"{type(node).__name__} is not allowed in an expression"


def _prepare(text: str):
    """Wrap ``text`` in parentheses (so it may span lines) and turn each ``^`` into ``**``.

    Returns the new source and a function mapping a (line, column) of the new source back to
    the 1-based (line, column) of ``text``.
    """
    src = "(" + text + ")"
    carets: list[tuple[int, int]] = []  # (line, col) in src of each '^' token
    try:
        toks = list(tokenize.generate_tokens(io.StringIO(src).readline))
    except tokenize.TokenError as exc:
        msg = str(exc.args[0]) if exc.args else "invalid syntax"
        hint = "an unclosed '(' or string" if "EOF" in msg else msg
        raise ExpressionError(f"invalid syntax ({hint})") from None
    except SyntaxError as exc:
        raise ExpressionError(f"invalid syntax ({exc.msg})") from None
    lines = src.split("\n")
    end = (len(lines), len(lines[-1]) - 1)  # the wrapping ')'
    depth = 0
    for tok in toks:
        if tok.type != tokenize.OP:
            continue
        if tok.string in "([{":
            depth += 1
        elif tok.string in ")]}":
            depth -= 1
            if depth == 0 and tok.start != end:  # closed the wrapper: unmatched in the text
                raise ExpressionError(f"unmatched '{tok.string}'",
                                      *_unmap_plain(tok.start[0], tok.start[1], []))
        elif tok.string in ("^", "^="):
            carets.append(tok.start)
    out_lines = src.split("\n")
    shifts: dict[int, list[int]] = {}
    for line, col in sorted(carets, reverse=True):
        s = out_lines[line - 1]
        out_lines[line - 1] = s[:col] + "**" + s[col + 1:]
        shifts.setdefault(line, []).append(col)
    new = "\n".join(out_lines)
    # positions of the inserted characters, in the new text, per line
    inserted = {ln: sorted(c + k for k, c in enumerate(sorted(cols)))
                for ln, cols in shifts.items()}

    def unmap(line: int, col: int) -> tuple[int, int]:
        return _unmap_plain(line, col, inserted.get(line, []))

    return new, unmap


def _unmap_plain(line: int, col: int, inserted: list[int]) -> tuple[int, int]:
    """0-based ``col`` of the prepared text -> 1-based (line, col) of the user's text."""
    col -= sum(1 for c in inserted if c < col)
    if line == 1:
        col -= 1  # the wrapping '('
    return line, max(col, 0) + 1
