"""Where each key and value of a TOML text is: ``path -> (line, column)``.

:mod:`tomllib` gives values but not their positions. This scanner walks a text that tomllib has
already accepted and records the start of every table header, key and value (array elements by
index), so that an error about ``plant.theta.a.phi[1]`` can name ``file:line:column``. It only
locates: the values themselves always come from tomllib.
"""

from __future__ import annotations

import bisect
import contextlib
import re

__all__ = ["Positions"]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
# Unrolled and possessive, so that matching keeps no state per character: memory stays linear
# in the text with a small constant, even for one string of megabytes.
_BASIC = re.compile(r'"[^"\\\n]*+(?:\\.[^"\\\n]*+)*+"')
_LITERAL = re.compile(r"'[^'\n]*+'")


class Positions:
    """Positions of the keys and values of one TOML text.

    Examples
    --------
    >>> p = Positions('[plant]\\norder = 2\\nphi = ["0",\\n  "-x2"]\\n')
    >>> p.value(("plant", "order")), p.value(("plant", "phi", 1))
    ((2, 9), (4, 3))
    """

    def __init__(self, text: str) -> None:
        self.text = text
        self._starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self.keys: dict[tuple, int] = {}
        self.values: dict[tuple, int] = {}
        # best effort: keep what was found
        with contextlib.suppress(IndexError, ValueError, RecursionError):
            self._scan()

    # -- queries ---------------------------------------------------------------------------
    def linecol(self, index: int) -> tuple[int, int]:
        """1-based (line, column) of a character index."""
        ln = bisect.bisect_right(self._starts, index) - 1
        return ln + 1, index - self._starts[ln] + 1

    def key(self, path: tuple) -> tuple[int, int] | None:
        """Position of the key (or table header) of ``path``, if found."""
        i = self.keys.get(tuple(path))
        return None if i is None else self.linecol(i)

    def value(self, path: tuple) -> tuple[int, int] | None:
        """Position of the value of ``path`` (an array element for an int component)."""
        i = self.values.get(tuple(path))
        return None if i is None else self.linecol(i)

    def value_index(self, path: tuple) -> int | None:
        return self.values.get(tuple(path))

    # -- scanner ---------------------------------------------------------------------------
    def _scan(self) -> None:
        s, n = self.text, len(self.text)
        i = 0
        table: tuple = ()
        aot: dict[tuple, int] = {}  # array-of-tables path -> current index
        while i < n:
            i = self._skip(i, newlines=True)
            if i >= n:
                break
            if s[i] == "[":
                double = s.startswith("[[", i)
                j = i + (2 if double else 1)
                keys, j = self._keys(j)
                j = s.index("]]" if double else "]", j) + (2 if double else 1)
                path = self._resolve(tuple(keys), aot)
                if double:
                    aot[tuple(keys)] = aot.get(tuple(keys), -1) + 1
                    path = path + (aot[tuple(keys)],)
                table = path
                self.keys.setdefault(table, i)
                self.values.setdefault(table, i)
                i = self._eol(j)
                continue
            keys, j = self._keys(i)
            path = table + tuple(keys)
            self.keys.setdefault(path, i)
            j = self._skip(j)
            j = self._skip(j + 1)  # '='
            j = self._value(j, path)
            i = self._eol(j)

    def _resolve(self, keys: tuple, aot: dict) -> tuple:
        """Insert the current index of each array of tables along a header path (linear in
        the path: only the arrays of tables seen are compared with it)."""
        at = sorted((len(p), i) for p, i in aot.items()
                    if len(p) < len(keys) and keys[:len(p)] == p)
        if not at:
            return keys
        out: list = []
        prev = 0
        for k, i in at:
            out.extend(keys[prev:k])
            out.append(i)
            prev = k
        out.extend(keys[prev:])
        return tuple(out)

    def _skip(self, i: int, newlines: bool = False) -> int:
        s, n = self.text, len(self.text)
        while i < n:
            c = s[i]
            if c in " \t\r" or (newlines and c == "\n"):
                i += 1
            elif c == "#" and newlines:
                while i < n and s[i] != "\n":
                    i += 1
            else:
                break
        return i

    def _skip_all(self, i: int) -> int:
        """Skip blanks, newlines and comments (inside arrays)."""
        s, n = self.text, len(self.text)
        while i < n:
            if s[i] in " \t\r\n":
                i += 1
            elif s[i] == "#":
                while i < n and s[i] != "\n":
                    i += 1
            else:
                break
        return i

    def _eol(self, i: int) -> int:
        s = self.text
        j = s.find("\n", i)
        return len(s) if j < 0 else j + 1

    def _keys(self, i: int) -> tuple[list[str], int]:
        """A dotted key starting at ``i``: its parts and the index after it."""
        s = self.text
        parts = []
        while True:
            i = self._skip(i)
            if s[i] in "\"'":
                end = self._string_end(i)
                raw = s[i + 1:end - 1]
                parts.append(_unescape(raw) if s[i] == '"' else raw)
                i = end
            else:
                m = _BARE.match(s, i)
                if not m:
                    raise ValueError("no key")
                parts.append(m.group(0))
                i = m.end()
            j = self._skip(i)
            if j < len(s) and s[j] == ".":
                i = j + 1
                continue
            return parts, j

    def _string_end(self, i: int) -> int:
        """Index after the string literal starting at ``i``."""
        s = self.text
        q = s[i]
        if s.startswith(q * 3, i):  # multi-line: the first closing triple quote not escaped
            j = i + 3
            while True:
                j = s.find(q * 3, j)
                if j < 0:
                    raise ValueError("unterminated string")
                k = j
                while q == '"' and k > i + 3 and s[k - 1] == "\\":
                    k -= 1
                if (j - k) % 2 == 0:
                    end = j + 3
                    while end < len(s) and s[end] == q and end - j < 5:  # """"" ends with ""
                        end += 1
                    return end
                j += 1
        m = (_BASIC if q == '"' else _LITERAL).match(s, i)
        if not m:
            raise ValueError("unterminated string")
        return m.end()

    def _value(self, i: int, path: tuple) -> int:
        s = self.text
        self.values.setdefault(path, i)
        c = s[i]
        if c in "\"'":
            return self._string_end(i)
        if c == "[":
            i, k = i + 1, 0
            while True:
                i = self._skip_all(i)
                if s[i] == "]":
                    return i + 1
                i = self._value(i, path + (k,))
                i = self._skip_all(i)
                if s[i] == ",":
                    i, k = i + 1, k + 1
        if c == "{":
            i += 1
            while True:
                i = self._skip(i)
                if s[i] == "}":
                    return i + 1
                keys, j = self._keys(i)
                sub = path + tuple(keys)
                self.keys.setdefault(sub, i)
                j = self._skip(j)
                j = self._skip(j + 1)
                i = self._skip(self._value(j, sub))
                if s[i] == ",":
                    i += 1
        j = i
        while j < len(s) and s[j] not in ",]}\n#":
            j += 1
        return j


def _unescape(raw: str) -> str:
    try:
        return raw.encode("latin-1", "backslashreplace").decode("unicode_escape")
    except UnicodeDecodeError:
        return raw
