"""Atomic file output: a crash never leaves a half-written file behind."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from .errors import ParameterError

__all__ = ["atomic_folder", "atomic_write", "atomic_write_text", "ensure_writable_dir"]


def atomic_write(path, write: Callable[[str], None]) -> None:
    """Call ``write(tmp_path)``, then rename the temporary file onto ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual file mode
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""

    def _w(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)

    atomic_write(path, _w)


def ensure_writable_dir(path, name: str = "output folder", param: str = "out") -> Path:
    """Create ``path`` if needed and check that files can be written in it.

    A refusal is a :class:`~rabc.errors.ParameterError` naming ``param``, the argument that
    gave ``path``.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(param, f"{name} {str(p)!r} exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=p)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(param, f"{name} {str(p)!r} is not writable: "
                                    f"{exc.strerror}") from None
    return p


def check_writable_dir(path, name: str = "output folder", param: str = "out") -> Path:
    """Check that ``path`` could be created and written in, without creating anything.

    For commands that check their arguments before they compute, so that a refusal leaves
    no empty folder behind; :func:`ensure_writable_dir` creates it when there is something to
    write.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ParameterError(param, f"{name} {str(p)!r} exists and is not a folder")
    q = p
    while not q.exists():
        q = q.parent
    if not q.is_dir():
        raise ParameterError(param, f"{name} {str(p)!r} cannot be created: {str(q)!r} is "
                                    "not a folder")
    if not os.access(q, os.W_OK | os.X_OK):
        raise ParameterError(param, f"{name} {str(p)!r} is not writable: permission denied "
                                    f"in {str(q)!r}")
    return p


def atomic_folder(path, write: Callable[[Path], list[str]]) -> list[str]:
    """Call ``write(staging)``, which writes files into an empty folder beside ``path`` and
    returns their names, then move them into ``path`` (created if needed): when ``write``
    fails, ``path`` is as it was (a folder it created is removed), with no file of this call
    in it."""
    existed = Path(path).exists()
    path = ensure_writable_dir(path)
    staging = Path(tempfile.mkdtemp(prefix=".staging.", dir=path))
    try:
        names = write(staging)
        for name in names:
            os.replace(staging / name, path / name)
        return names
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        if not existed:
            shutil.rmtree(path, ignore_errors=True)
        raise
    finally:
        shutil.rmtree(staging, ignore_errors=True)
