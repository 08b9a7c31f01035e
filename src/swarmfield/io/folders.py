"""Output folders written all or nothing.

Every folder swarmfield writes (``run --out``, ``reproduce --out``, ``bench traps --out``) is
built in a hidden sibling, ``.NAME.staging-PID-XXXX``, and moved into place with one rename:
at every instant ``NAME`` is the complete old folder, the complete new one, or absent. On Linux
the replacement of an existing folder is one atomic exchange (``renameat2`` with
``RENAME_EXCHANGE``); elsewhere the old folder is first renamed aside.

A folder swarmfield wrote holds a marker file, `MARKER`. An existing one is replaced,
wholly (no stale figures), only when asked (``force``); a non-empty folder without the marker
is never written into. An existing output file is replaced only when asked too
([`check_file`][]). Staging folders left by killed processes are removed by the next write
to the same place and ignored by every reader.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import glob
import json
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from swarmfield.errors import OutputError

#: The file that marks a folder as written by swarmfield.
MARKER = ".swarmfield"
_RENAME_NOREPLACE, _RENAME_EXCHANGE, _AT_FDCWD = 1, 2, -100


def _libc_renameat2() -> Any:
    if not sys.platform.startswith("linux"):
        return None
    try:
        return ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return None


_renameat2 = _libc_renameat2()


def _rename2(src: Path, dst: Path, flags: int) -> bool:
    """``renameat2(src, dst, flags)``; False where the system or file system lacks it."""
    if _renameat2 is None:
        return False
    if _renameat2(_AT_FDCWD, os.fsencode(src), _AT_FDCWD, os.fsencode(dst), flags) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.ENOSYS, errno.EINVAL):
        return False
    raise OSError(code, os.strerror(code), str(dst))


def _is_ours(folder: Path) -> bool:
    return (folder / MARKER).is_file()


def check_target(out: Path, force: bool) -> None:
    """Refuse an output folder that cannot or must not be written, before any work is done.

    Raises
    ------
    OutputError
        The path is a file or lies under one, its nearest existing folder is not writable,
        it holds an earlier result and ``force`` is false, or it is a non-empty folder that
        swarmfield did not write.
    """
    if out.exists() or out.is_symlink():
        if not out.is_dir():
            raise OutputError(f"{out}: exists and is not a folder")
        try:
            empty = next(out.iterdir(), None) is None
        except OSError as err:
            raise OutputError(f"{out}: cannot list ({err.strerror})") from None
        if not empty and not _is_ours(out):
            raise OutputError(
                f"{out}: a non-empty folder swarmfield did not write; give a new or empty folder"
            )
        if not empty and not force:
            raise OutputError(f"{out}: holds an earlier result; add --force to replace it")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise OutputError(f"{out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{out}: cannot write in {parent} (permission denied)")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _remove_orphans(folder: Path, prefix: str) -> None:
    """Remove entries ``<prefix><PID>...`` of ``folder`` whose process ``PID`` is gone."""
    for path in folder.glob(f"{glob.escape(prefix)}*"):
        digits = path.name[len(prefix) :].split("-", 1)[0].split(".", 1)[0]
        if digits.isascii() and digits.isdigit() and not _alive(int(digits)):
            if path.is_dir():
                shutil.rmtree(path, ignore_errors=True)
            else:
                path.unlink(missing_ok=True)


def _staging_folder(out: Path) -> Path:
    """A new hidden sibling of ``out``, named after this process (see `_remove_orphans`)."""
    return Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.staging-{os.getpid()}-"))


def _publish(stage: Path, out: Path, force: bool) -> None:
    """Move the complete ``stage`` to ``out`` in one step (see the module docstring)."""
    if not (out.exists() or out.is_symlink()):
        try:
            if not _rename2(stage, out, _RENAME_NOREPLACE):
                os.rename(stage, out)
        except OSError as err:
            if err.errno in (errno.EEXIST, errno.ENOTEMPTY):
                raise OutputError(f"{out}: written by another process meanwhile") from None
            raise
        return
    check_target(out, force)
    if _rename2(stage, out, _RENAME_EXCHANGE):
        shutil.rmtree(stage, ignore_errors=True)  # now holds the old folder
        return
    aside = _staging_folder(out)
    os.rename(out, aside / "old")
    os.rename(stage, out)
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def staged(
    out: str | Path, force: bool = False, marker: dict[str, Any] | None = None
) -> Iterator[Path]:
    """Build an output folder in a staging folder and publish it whole when the block ends.

    Parameters
    ----------
    out
        The folder to produce.
    force
        Replace an earlier swarmfield folder at ``out`` (wholly).
    marker
        Written into `MARKER` as JSON when the block ends (for example
        ``{"kind": "run"}``); the block may still change it.

    Yields
    ------
    Path
        The staging folder to write into. If the block raises, nothing is published and the
        staging folder is removed.

    Raises
    ------
    OutputError
        ``out`` cannot or must not be written ([`check_target`][]), or writing failed
        (disk full, permissions): one line naming the folder.
    """
    out = Path(out)
    check_target(out, force)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        _remove_orphans(out.parent, f".{out.name}.staging-")
        stage = _staging_folder(out)
    except OSError as err:
        raise OutputError(f"{out}: cannot write ({err.strerror or err})") from None
    try:
        yield stage
        (stage / MARKER).write_text(json.dumps(marker or {}) + "\n", encoding="utf-8")
        os.chmod(stage, 0o777 & ~_umask())
        _publish(stage, out, force)
    except OSError as err:
        raise OutputError(f"{out}: cannot write ({err.strerror or err})") from None
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def check_file(path: Path, option: str, suffixes: tuple[str, ...], force: bool) -> None:
    """Refuse an output file path before any work: a folder, a wrong suffix (any case), an
    existing file unless ``force`` (the rule of [`check_target`][] for folders), or a place
    that cannot be written.

    Raises
    ------
    OutputError
        Naming ``option`` and the problem.
    """
    if path.suffix.lower() not in suffixes:
        raise OutputError(f"{option}: {path.name}: expected a {' or '.join(suffixes)} file")
    if path.is_dir():
        raise OutputError(f"{option}: {path} is a folder; give a file name")
    if (path.exists() or path.is_symlink()) and not force:
        raise OutputError(f"{option}: {path} exists; add --force to replace it")
    parent = path.absolute().parent
    if not parent.is_dir():
        raise OutputError(f"{option}: {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option}: cannot write in {parent} (permission denied)")


def write_file(path: Path, data: bytes) -> None:
    """Write one file in place of ``path`` all or nothing (temporary name, then rename);
    temporary files of killed writers to the same name are removed.

    Raises
    ------
    OutputError
        On any write failure, naming the file.
    """
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        _remove_orphans(path.parent, f".{path.name}.")
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as err:
        raise OutputError(f"{path}: cannot write ({err.strerror or err})") from None
    finally:
        tmp.unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
