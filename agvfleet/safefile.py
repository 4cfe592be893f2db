"""Input files read defensively: a regular file under a size cap, never a FIFO or a device.

A scenario or floor named on the command line may be anything: a FIFO (``open()`` would
block until a writer comes), ``/dev/zero`` (endless), a directory, a file of gigabytes.
:func:`read_regular` opens without blocking, checks the open file (``fstat``: a regular
file, at most ``max_bytes``) and reads at most ``max_bytes + 1`` bytes, so a file that
grows while it is read is caught too. It raises :class:`InputFileError` with a one-line
message, which the callers turn into their own error naming the file and field.

>>> import tempfile, os
>>> with tempfile.TemporaryDirectory() as d:
...     read_regular(d, 10)
Traceback (most recent call last):
...
agvfleet.safefile.InputFileError: is a directory, not a file
"""

from __future__ import annotations

import os
import stat
from typing import Callable

__all__ = ["InputFileError", "MAX_SCENARIO_BYTES", "MAX_FLOOR_BYTES", "read_regular", "read_input", "read_input_text"]

#: The largest scenario file read (bytes): 64 MiB, far beyond any hand-written scenario
#: (a 40,000-node floor written out in full is about 3 MB).
MAX_SCENARIO_BYTES = 64 * 1024 * 1024
#: The largest floor file read (bytes): an imported map or plant model may be big.
MAX_FLOOR_BYTES = 200_000_000


class InputFileError(OSError):
    """An input file that cannot or must not be read (the message says why, in one line)."""


def read_regular(path: str | os.PathLike, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path``, at most ``max_bytes`` of them.

    Raises :class:`FileNotFoundError` when there is no such file, and
    :class:`InputFileError` for a directory, a FIFO, a device or a socket, a file larger
    than ``max_bytes`` (bytes), or one that cannot be read. Never blocks on a FIFO."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise
    except IsADirectoryError:
        raise InputFileError("is a directory, not a file") from None
    except OSError as err:
        raise InputFileError(f"cannot read: {err.strerror or err}") from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputFileError("is a directory, not a file")
        if not stat.S_ISREG(info.st_mode):
            raise InputFileError(f"is a {_kind(info.st_mode)}, not a regular file")
        if info.st_size > max_bytes:
            raise InputFileError(f"{info.st_size:,} bytes is beyond the limit of {max_bytes:,} bytes")
        chunks = []
        left = max_bytes + 1
        while left > 0:
            try:
                chunk = os.read(fd, min(left, 1 << 20))
            except OSError as err:
                raise InputFileError(f"cannot read: {err.strerror or err}") from None
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
        data = b"".join(chunks)
        if len(data) > max_bytes:
            raise InputFileError(f"grew beyond the limit of {max_bytes:,} bytes while being read")
        return data
    finally:
        os.close(fd)


def read_input(path: str | os.PathLike, max_bytes: int, what: str,
               error: Callable[[str, str, str], Exception], source: str | None = None) -> bytes:
    """:func:`read_regular`, with every way it fails as one ``error(source, "file", message)``.

    ``what`` names the file in the message for a directory ("a scenario file"); ``error`` is the
    caller's error class (``ScenarioError``, ``FloorFileError``: source, field, message), which the
    command line turns into one line and exit status 2.
    """
    source = os.fspath(path) if source is None else source
    try:
        return read_regular(path, max_bytes)
    except FileNotFoundError:
        raise error(source, "file", "no such file") from None
    except InputFileError as err:
        message = f"is a directory, not {what}" if str(err).startswith("is a directory") else str(err)
        raise error(source, "file", message) from None
    except OSError as err:
        raise error(source, "file", f"cannot read: {err.strerror or err}") from None


def read_input_text(path: str | os.PathLike, max_bytes: int, what: str,
                    error: Callable[[str, str, str], Exception], source: str | None = None) -> str:
    """:func:`read_input` decoded as UTF-8; bytes that are not UTF-8 are ``error(source, "file", ...)``
    too, with the offset of the first bad byte."""
    source = os.fspath(path) if source is None else source
    raw = read_input(path, max_bytes, what, error, source)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise error(source, "file", f"not UTF-8 text (byte {err.start})") from None


def _kind(mode: int) -> str:
    if stat.S_ISFIFO(mode):
        return "FIFO (named pipe)"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "device"
    if stat.S_ISSOCK(mode):
        return "socket"
    return "special file"
