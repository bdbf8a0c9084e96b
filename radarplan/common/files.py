"""The one read path and the one write path for every file the tool opens or writes.

Reading: a file is opened without following it into a FIFO or a device (``O_NONBLOCK``,
then ``fstat`` on the open descriptor, so nothing is swapped in between), must be a
regular file no larger than its cap, and, when it belongs to a folder, must resolve
(links followed) inside that folder.  Writing: a target that exists must be a regular
file, never one of the files being read; the data go to a file beside it that is renamed
over it, and any failure removes that file, so nothing is half-written.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import stat
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

MAX_JSON_DEPTH = 64
MAX_NUMBER_DIGITS = 40


class FileProblem(Exception):
    """One line saying what is wrong with a file (its name first, never its content)."""

    def __init__(self, name: str, message: str, line: int | None = None):
        self.name, self.message, self.line = name, message, line
        where = name if line is None else f"{name}:{line}"
        super().__init__(f"{where}: {message}")


def inside(base_dir: Path, name: str | Path) -> Path:
    """``name`` resolved against ``base_dir``, links followed; FileProblem when it lands
    outside that folder."""
    base = Path(base_dir).resolve()
    path = (base / name).resolve()
    if not path.is_relative_to(base):
        raise FileProblem(str(name), "is outside its folder; the files it names must lie "
                                     "in it or below")
    return path


def read_bytes(path: Path, max_bytes: int, name: str | None = None,
               within: Path | None = None) -> bytes:
    """The bytes of a small regular file; ``within``: the folder it must lie in."""
    name = str(path) if name is None else name
    if within is not None:   # a relative ``path`` is the caller's, not the folder's
        path = inside(within, Path(os.path.abspath(path)))
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise FileProblem(name, "no such file") from None
    except IsADirectoryError:
        raise FileProblem(name, "is a directory, not a file") from None
    except OSError as exc:
        raise FileProblem(name, f"cannot be read ({exc.strerror})") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise FileProblem(name, "is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise FileProblem(name, "is not a regular file (a FIFO, socket or device)")
        if info.st_size > max_bytes:
            raise FileProblem(name, f"is too large (more than {max_bytes} bytes)")
        chunks, total = [], 0
        while True:
            chunk = os.read(fd, 1 << 20)
            if not chunk:
                break
            total += len(chunk)
            if total > max_bytes:   # grew while being read
                raise FileProblem(name, f"is too large (more than {max_bytes} bytes)")
            chunks.append(chunk)
        return b"".join(chunks)
    except OSError as exc:
        raise FileProblem(name, f"cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)


def sha256_hex(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def sha256_file(path: Path) -> str:
    """The SHA-256 of a file this tool wrote (read in blocks: results can be large)."""
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_text(path: Path, max_bytes: int, name: str | None = None,
              within: Path | None = None) -> str:
    """UTF-8 text (a byte-order mark, as spreadsheets write it, is dropped)."""
    data = read_bytes(path, max_bytes, name, within)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise FileProblem(str(path) if name is None else name,
                          f"not a UTF-8 text file (byte {exc.start})") from None


def _bounded_int(text: str) -> int:
    if len(text.lstrip("-")) > MAX_NUMBER_DIGITS:
        raise ValueError(f"a number of {len(text.lstrip('-'))} digits is too long")
    return int(text)


def _bounded_float(text: str) -> float:
    if len(text) > 2 * MAX_NUMBER_DIGITS:
        raise ValueError(f"a number of {len(text)} characters is too long")
    return float(text)


def _refuse_constant(name: str):
    raise ValueError(f"{name} is not JSON")


def json_depth_ok(text: str, limit: int = MAX_JSON_DEPTH) -> bool:
    """Whether brackets nest at most ``limit`` deep (strings skipped): checked before
    parsing, so a document nested 100 000 deep never reaches the recursive parser."""
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def parse_json(text: str, name: str):
    """JSON with bounded nesting and number sizes, and no NaN or Infinity."""
    if not json_depth_ok(text):
        raise FileProblem(name, f"nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        return json.loads(text, parse_int=_bounded_int, parse_float=_bounded_float,
                          parse_constant=_refuse_constant)
    except json.JSONDecodeError as exc:
        raise FileProblem(name, f"not valid JSON ({exc.msg})", exc.lineno) from None
    except (ValueError, RecursionError) as exc:
        raise FileProblem(name, f"not valid JSON ({exc})") from None


def read_json(path: Path, max_bytes: int, name: str | None = None,
              within: Path | None = None):
    name = str(path) if name is None else name
    return parse_json(read_text(path, max_bytes, name, within), name)


def finite_json(value):
    """``value`` with every non-finite float as None: JSON has no NaN."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    return value


def json_text(value, indent: int | None = 2) -> str:
    """Strict JSON (RFC 8259: no NaN or Infinity), numpy scalars as numbers."""
    return json.dumps(finite_json(_plain(value)), indent=indent, allow_nan=False)


def _plain(value):
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):   # numpy scalar
        return value.item()
    return value


def check_target(target: Path, protected: Iterable[Path] = ()) -> None:
    """FileProblem unless ``target`` may be written over: absent, or a regular file that
    is none of ``protected`` (the files a command is reading)."""
    name = str(target)
    try:
        info = os.lstat(target)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise FileProblem(name, f"cannot be written ({exc.strerror})") from None
    if info is not None:
        if stat.S_ISDIR(info.st_mode):
            raise FileProblem(name, "is a directory; name the file to write")
        if stat.S_ISLNK(info.st_mode):
            raise FileProblem(name, "is a symbolic link; name a regular file to write")
        if not stat.S_ISREG(info.st_mode):
            raise FileProblem(name, "is not a regular file (a FIFO, socket or device); "
                                    "refusing to replace it")
    resolved = target.resolve()
    for path in protected:
        if Path(path).resolve() == resolved:
            raise FileProblem(name, "is a file of the result being read; write elsewhere")
    parent = resolved.parent
    if not parent.is_dir():
        raise FileProblem(name, "its folder does not exist")


def write_atomic(target: Path, produce: Callable[[Path], None],
                 protected: Iterable[Path] = ()) -> None:
    """``produce(tmp)`` writes the data to a file beside ``target``, which is then renamed
    over it; on any failure the temporary file is removed and ``target`` is unchanged."""
    target = Path(target)
    check_target(target, protected)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".radarplan-new",
                                    dir=target.resolve().parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        produce(tmp)
        check_target(target, protected)   # nothing swapped in meanwhile
        os.chmod(tmp, _mode_for(target))
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _mode_for(target: Path) -> int:
    """The target's own mode when it exists, else what a new file gets under the umask."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def write_text_atomic(target: Path, text: str, protected: Iterable[Path] = ()) -> None:
    write_atomic(target, lambda tmp: tmp.write_text(text, encoding="utf-8"), protected)


__all__ = ["FileProblem", "check_target", "finite_json", "inside", "json_text", "parse_json",
           "read_bytes", "read_json", "read_text", "write_atomic", "write_text_atomic"]
