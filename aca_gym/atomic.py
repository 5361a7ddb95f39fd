"""Atomic file writes: a result or checkpoint is either the old file or the complete new one, never half.

Write to a temporary file in the same folder, flush and fsync it, then ``os.replace`` it over the target
(atomic on POSIX and Windows when both are on one file system).  The temporary file is named
``.<target name>.<host>-<pid>.<random><suffix>``; a writer killed before it could clean up (SIGKILL,
power loss) leaves it behind, and the next write of the same target on that host removes the temporary
files of writers that no longer run.  :func:`read_json_object` reads such a JSON file back, with a one-line
error naming the file.
"""

from __future__ import annotations

import glob
import json
import os
import re
import socket
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "write_text_atomic", "write_json_atomic", "check_output_path", "read_json_object"]


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _host_tag() -> str:
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname()) or "host"


def _running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # it exists (another user's) or we cannot tell: keep its file
    return True


def _remove_orphans(target: Path) -> None:
    """Remove the temporary files of ``target`` left by writers on this host whose process has ended."""
    prefix = f".{target.name}.{_host_tag()}-"
    for path in target.parent.glob(glob.escape(prefix) + "*"):
        pid = path.name[len(prefix) :].split(".", 1)[0]
        if pid.isdigit() and not _running(int(pid)):
            path.unlink(missing_ok=True)


def _naming_target(exc: OSError, target: Path, tmp: Path | None) -> OSError:
    """``exc`` as an OSError whose ``filename`` is ``target`` (the user's path), never the temporary file; a
    folder in the way (``mkdir``) is kept in the message."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    named = None if exc.filename is None else Path(exc.filename)
    temporary = named is not None and named.parent == target.parent and named.name.startswith(f".{target.name}.")
    if named is not None and named not in (target, tmp) and not temporary:
        reason = f"{reason} ({exc.filename})"
    err = OSError(exc.errno, f"cannot write it: {reason}")
    err.filename = str(target)
    return err


@contextmanager
def atomic_path(target: str | Path, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path beside ``target``; on success it replaces ``target`` atomically.

    Use it for writers that want a file name (``model.save(tmp)``, ``fig.savefig(tmp)``).  On an
    exception the temporary file is removed and ``target`` is left as it was.  Temporary files of
    ``target`` left by killed writers on this host are removed first.

    Raises
    ------
    OSError
        When the folder, the temporary file or the final replace cannot be made: ``filename`` is ``target``
        (never the temporary file), so the one-line error names the path the user gave.
    """
    target = Path(target)
    tmp: Path | None = None
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        _remove_orphans(target)
        prefix = f".{target.name}.{_host_tag()}-{os.getpid()}."
        fd, tmp_name = tempfile.mkstemp(prefix=prefix, suffix=suffix or target.suffix, dir=target.parent)
        os.close(fd)
        tmp = Path(tmp_name)
    except OSError as exc:
        raise _naming_target(exc, target, tmp) from exc
    try:
        # mkstemp makes the file private (0600); give the result the mode a plain open() would.
        os.chmod(tmp, 0o666 & ~_current_umask())
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.filename is not None and Path(exc.filename) in (tmp, target):
            raise _naming_target(exc, target, tmp) from exc
        raise


def check_output_path(target: str | Path, *, folder: bool = False) -> Path:
    """Check, before any work, that ``target`` can be written; return it as a Path.

    The nearest existing ancestor of ``target`` must be a folder in which a file can be created (probed
    with a temporary file that is removed at once); ``target`` itself must not be a folder (for a file)
    or a file (for ``folder=True``).  Missing folders in between are fine: the writers create them.

    Raises
    ------
    ValueError
        Naming ``target`` as given and what is in the way.
    """
    target = Path(target)
    if folder and target.exists() and not target.is_dir():
        raise ValueError(f"{target} exists and is not a folder")
    if not folder and target.is_dir():
        raise ValueError(f"{target} is a folder, not a file")
    ancestor = target if folder else target.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    ancestor = ancestor if str(ancestor) else Path(".")
    if not ancestor.is_dir():
        raise ValueError(f"cannot write {target}: {ancestor} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".aca-gym-probe.", dir=ancestor)
    except OSError:
        raise ValueError(f"cannot write {target}: folder {ancestor} is not writable") from None
    os.close(fd)
    os.unlink(probe)
    return target


def write_text_atomic(target: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``target`` atomically; return the path."""
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(target)


def write_json_atomic(target: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``target`` atomically; return the path."""
    return write_text_atomic(target, json.dumps(data, indent=2, sort_keys=False) + "\n")


def read_json_object(path: str | Path, label: str) -> dict[str, Any]:
    """Read a JSON file that must hold an object; ValueError starting with ``label`` and naming the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{label}: {path} does not exist")
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{label}: {path} is not JSON ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{label}: {path} must hold a JSON object, got {type(data).__name__}")
    return data
