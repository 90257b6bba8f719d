"""Atomic file output: a result, a report or a figure is either wholly written or not at all.

Only a regular file is ever replaced; a symbolic link is followed, not replaced. A character
device (/dev/null, a terminal) or a FIFO given as an output is written in place; anything else
that is not a regular file is refused. The temporary file beside a target is named
`.NAME.PID.XXXXXXXX.SUFFIX`, so that one left by a killed writer is recognised, and removed, by
the next write to that target.
"""

from __future__ import annotations

import errno
import json
import math
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


class OutputError(ValueError):
    """An output path that navopt cannot or must not write (bad input, exit status 2)."""


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; on success it replaces `path`, on error it is
    removed and `path` is left as it was. A device or FIFO is yielded itself, written in place.
    A write that fails (a full disk, /dev/full, a FIFO whose reader left) is an OutputError."""
    target = Path(path)
    if _written_in_place(target):
        with _open_for_writing(target), _write_failure(target):
            yield target
        return
    target = Path(os.path.realpath(target))  # through a symlink: the link stays, its file changes
    _remove_stale_temporaries(target)
    tmp = _temporary(target)
    try:
        with _write_failure(target):
            yield tmp
            os.chmod(tmp, _file_mode(target))  # mkstemp makes 0600; outputs are for sharing
            os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


@contextmanager
def _write_failure(target: Path) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        raise OutputError(f"{target}: cannot be written ({exc.strerror or exc})") from None


def check_output(path: str | Path) -> None:
    """Raise OutputError unless `path` can be written: a regular file or a new one in a
    writable directory (probed by creating a file there), a character device, or a FIFO that
    has a reader. A device or FIFO is opened now and held open until it is written, so that a
    FIFO with no reader is refused before the work, and its reader does not see the end of its
    stream before the output comes."""
    target = Path(path)
    if _written_in_place(target):
        key = os.path.realpath(target)
        if key not in _HELD:
            _HELD[key] = _open_writer(target)
        return
    if not target.parent.is_dir():
        raise OutputError(f"{target}: directory {target.parent} does not exist")
    _temporary(target).unlink()


def check_output_dir(path: str | Path) -> None:
    """Raise OutputError unless `path` is, or can be made, a directory navopt can write in."""
    folder = Path(path)
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{folder}: {existing} exists and is not a directory")
    _temporary(existing / "probe", shown=folder).unlink()


def _written_in_place(target: Path) -> bool:
    """True for a character device or a FIFO; raises OutputError for anything else that
    exists and is not a regular file (a directory, a socket, a block device)."""
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return False
    except OSError as exc:
        raise OutputError(f"{target}: cannot be written ({exc.strerror})") from None
    if stat.S_ISREG(mode):
        return False
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return True
    kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file, device or FIFO"
    raise OutputError(f"{target}: is {kind}; refusing to replace it")


# Devices and FIFOs opened by check_output, by real path: held until they are written.
_HELD: dict[str, int] = {}


@contextmanager
def _open_for_writing(target: Path) -> Iterator[None]:
    """Hold `target` open for writing while the caller writes it (the descriptor check_output
    opened, or a new one): a reader that is there does not see the end of its stream between
    this open and the caller's."""
    fd = _HELD.pop(os.path.realpath(target), None)
    if fd is None:
        fd = _open_writer(target)
    try:
        yield
    finally:
        os.close(fd)


def _open_writer(target: Path) -> int:
    """A descriptor writing to a device or FIFO; a FIFO with no reader is refused at once
    (opening it blocking would hang)."""
    try:
        return os.open(target, os.O_WRONLY | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno == errno.ENXIO:
            raise OutputError(f"{target}: a FIFO with no reader") from None
        raise OutputError(f"{target}: cannot be written ({exc.strerror})") from None


def _temporary(target: Path, shown: Path | None = None) -> Path:
    """A new empty file beside `target`, named for the pid of this process; an error names
    `shown` (default: `target`)."""
    try:
        fd, tmp = tempfile.mkstemp(
            dir=target.parent, prefix=f".{target.name}.{os.getpid()}.", suffix=target.suffix
        )
    except OSError as exc:
        raise OutputError(
            f"{shown or target}: cannot write in {target.parent} ({exc.strerror})"
        ) from None
    os.close(fd)
    return Path(tmp)


def _remove_stale_temporaries(target: Path) -> None:
    """Remove the temporaries of `target` that writers since killed left behind; never one
    of a process still alive (it may be writing it now)."""
    pattern = re.compile(
        rf"\.{re.escape(target.name)}\.(\d+)\.[a-z0-9_]{{8}}{re.escape(target.suffix)}"
    )
    try:
        names = os.listdir(target.parent)
    except OSError:
        return
    for name in names:
        match = pattern.fullmatch(name)
        if match and not _alive(int(match[1])):
            (target.parent / name).unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except (ProcessLookupError, OverflowError):  # no such process; no pid is that large
        return False
    except PermissionError:  # another user's process
        pass
    return True


def _file_mode(target: Path) -> int:
    """The existing file's permissions, or what a plain open() would give a new file."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


def write_text(path: str | Path, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path: str | Path, data) -> None:
    """Strict JSON: a non-finite number (d_min with no obstacle in sight is inf) becomes null."""
    write_text(path, _strict_json(data, indent=2) + "\n")


def json_line(data) -> str:
    """`data` as one line of strict JSON, as write_json writes it (the CLI's --json output)."""
    return _strict_json(data)


def _strict_json(data, **options) -> str:
    """`data` as strict JSON, encoded by json's C encoder where it holds no inf or NaN, as
    nearly every result does; walked by `strict` only where it does. The walk in Python cost
    21 ms a query of `navopt go --json` on a 931-obstacle map, four times the answer."""
    try:
        return json.dumps(data, allow_nan=False, **options)
    except ValueError:  # a non-finite float
        return json.dumps(strict(data), allow_nan=False, **options)


def strict(value):
    """A copy of `value` with every non-finite float as None: strict JSON has no inf or NaN."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict(v) for v in value]
    return value


@contextmanager
def atomic_dir(path: str | Path) -> Iterator[Path]:
    """Yield a temporary folder beside `path`; on success it takes the place of `path` (an
    existing folder there is removed only then), on error it is removed and `path` is left as
    it was. Anything but a folder at `path` is refused (NotADirectoryError), never replaced."""
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise NotADirectoryError(f"{target}: exists and is not a directory; refusing to replace it")
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}."))
    try:
        yield tmp
        os.chmod(tmp, 0o777 & ~_umask())  # mkdtemp makes 0700; outputs are for sharing
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old."))
            os.replace(target, old / target.name)
            try:
                os.replace(tmp, target)
            except BaseException:
                os.replace(old / target.name, target)
                raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
