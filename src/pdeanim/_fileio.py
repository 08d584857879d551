"""Atomic, no-clobber output files.

Every writer in pdeanim goes through :func:`atomic_output`: the data is written
to a temporary file beside the target and renamed over it only once complete,
so a crash or Ctrl-C never leaves a half-written output behind. An existing
output is refused unless ``force`` is true.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from .errors import PdeanimError


def _umask_mode(directory: bool = False) -> int:
    """The permissions a normally created file (or folder) gets: 0o666 (0o777) less the umask."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def check_writable(path, force: bool = False) -> Path:
    """Return ``path`` as a Path, refusing to clobber an existing file without ``force``."""
    path = Path(path)
    if path.exists() and not force:
        raise PdeanimError(f"{path}: already exists; pass --force (force=True) to overwrite it")
    if path.is_dir():
        raise PdeanimError(f"{path}: is a folder; give a file name for this output")
    parent = path.parent if str(path.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise PdeanimError(f"{path}: cannot create its folder {parent} ({exc.strerror})") from None
    return path


def _mkstemp(path: Path, **kw):
    """mkstemp beside ``path``, with an error that names the output rather than the temporary file."""
    try:
        return tempfile.mkstemp(dir=path.parent, **kw)
    except OSError as exc:
        raise PdeanimError(f"{path}: cannot write in {path.parent} ({exc.strerror})") from None


@contextlib.contextmanager
def atomic_path(path, force: bool = False):
    """Yield a temporary path to write to (for libraries that want a file name).

    The temporary file keeps the target's suffix, so format detection by
    extension still works; it is renamed to ``path`` on success.
    """
    path = check_writable(path, force)
    fd, tmp = _mkstemp(path, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, _umask_mode())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_output(path, force: bool = False, mode: str = "wb"):
    """Context manager yielding a file object; the file appears at ``path`` only on success.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> with atomic_output(os.path.join(d, "a.txt"), mode="w") as f:
    ...     _ = f.write("hello")
    >>> open(os.path.join(d, "a.txt")).read()
    'hello'
    """
    with atomic_path(path, force) as tmp:
        with open(tmp, mode) as f:
            yield f


@contextlib.contextmanager
def atomic_directory(path, force: bool = False):
    """Yield a temporary directory that replaces ``path`` (a folder output) on success."""
    path = Path(path)
    if path.exists() and not force:
        raise PdeanimError(f"{path}: already exists; pass --force (force=True) to overwrite it")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent))
    except OSError as exc:
        raise PdeanimError(f"{path}: cannot write in {path.parent} ({exc.strerror})") from None
    try:
        yield tmp
        os.chmod(tmp, _umask_mode(directory=True))
        if path.exists():
            if path.is_dir():
                shutil.rmtree(path)
            else:
                path.unlink()
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
