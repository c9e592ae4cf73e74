"""Files and folders written safely: outputs checked before the work, writes atomic by rename,
permissions that follow the umask, and temporary names that a later run can clean up.

A temporary name is ``.<name>.<pid>.tmp-<random>`` beside its target, so that the temporary
entries of a killed process (whose pid is gone) can be told from those of a live one, and a
signal handler can remove this process's own (:func:`remove_pending`).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from trirotor.errors import InputError

__all__ = [
    "check_output_file",
    "check_output_folder",
    "remove_leftovers",
    "remove_pending",
    "replace_folder",
    "temporary_file",
    "temporary_folder",
    "user_cache_dir",
    "write_text_atomic",
    "write_text_once",
]


def user_cache_dir() -> Path:
    """``~/.cache/trirotor``: the default home of the kernel and JAX caches."""
    return Path.home() / ".cache" / "trirotor"


_PENDING: set[Path] = set()
"""This process's temporary files and folders that are not renamed into place yet."""


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _check_parent(path: Path, field: str) -> None:
    parent = path.parent
    if not parent.exists():
        raise InputError(f"{field}: {path}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"{field}: {path}: {parent} is not a folder")
    try:  # a probe, not os.access: root passes access checks that the file system refuses
        fd, probe = tempfile.mkstemp(dir=parent, prefix=_prefix(path), suffix=".probe")
    except OSError as exc:
        raise InputError(
            f"{field}: {path}: the folder {parent} is not writable ({exc.strerror})"
        ) from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(path: str | os.PathLike[str], field: str = "out") -> Path:
    """``path`` if a file can be written there (its folder exists and is writable, and it is not
    a folder), else :class:`InputError`. Call it before the work that produces the file."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{field}: {path} is a folder; give a file name")
    _check_parent(path, field)
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{field}: {path} exists and is not writable")
    return path


def check_output_folder(path: str | os.PathLike[str], field: str = "out") -> Path:
    """``path`` if results can be written into it (an existing writable folder, or a new one in an
    existing writable folder), else :class:`InputError`."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{field}: {path} exists and is not a folder")
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(f"{field}: the folder {path} is not writable")
        return path
    _check_parent(path, field)
    return path


def _prefix(path: Path) -> str:
    return f".{path.name}.{os.getpid()}.tmp-"


def remove_leftovers(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary siblings of ``path`` left by processes that no longer run."""
    path = Path(path)
    removed = []
    if not path.parent.is_dir():
        return removed
    for entry in path.parent.glob(f".{path.name}.*.tmp-*"):
        pid = entry.name[len(path.name) + 2 :].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid() or _alive(int(pid)):
            continue
        _remove(entry)
        removed.append(entry)
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry, ignore_errors=True)
    else:
        entry.unlink(missing_ok=True)


def remove_pending() -> None:
    """Remove this process's temporary files and folders (for a signal handler)."""
    for entry in list(_PENDING):
        _remove(entry)
        _PENDING.discard(entry)


@contextlib.contextmanager
def _temporary_beside(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path`` (mode as the umask allows), removed when the block ends."""
    remove_leftovers(path)
    fd, name = tempfile.mkstemp(dir=path.parent, prefix=_prefix(path), suffix=path.suffix)
    tmp = Path(name)
    _PENDING.add(tmp)
    try:
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_umask())
        yield tmp
    finally:
        _PENDING.discard(tmp)
        tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def temporary_file(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary file beside ``path`` (mode as the umask allows) that becomes ``path`` when the
    block ends without an exception, and is removed otherwise."""
    path = Path(path)
    with _temporary_beside(path) as tmp:
        yield tmp
        os.replace(tmp, path)


@contextlib.contextmanager
def temporary_folder(path: str | os.PathLike[str]) -> Iterator[Path]:
    """A temporary folder beside ``path``, removed if the block raises; the caller moves it into
    place with :func:`replace_folder` inside the block."""
    path = Path(path)
    remove_leftovers(path)
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=_prefix(path)))
    _PENDING.add(tmp)
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        yield tmp
    finally:
        _PENDING.discard(tmp)
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def replace_folder(new: Path, path: str | os.PathLike[str]) -> Path:
    """Move the folder ``new`` to ``path``: an old ``path`` is first renamed aside, the new one
    renamed in, and only then the old one removed, so ``path`` always holds a whole result."""
    path = Path(path)
    old = None
    if path.exists():
        old = Path(tempfile.mkdtemp(dir=path.parent, prefix=_prefix(path)))
        _PENDING.add(old)
        os.replace(path, old / path.name)
    try:
        os.replace(new, path)
    except BaseException:
        if old is not None:
            os.replace(old / path.name, path)  # put the old result back
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
            _PENDING.discard(old)
    return path


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one."""
    path = Path(path)
    with temporary_file(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_text_once(path: str | os.PathLike[str], text: str) -> bool:
    """Create ``path`` with ``text`` unless it exists: readers see no file or the whole text, and
    an existing file is never replaced (of concurrent writers, the first to finish stays). True
    if this call created it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with _temporary_beside(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
        try:
            os.link(tmp, path)
        except FileExistsError:
            return False
        return True
