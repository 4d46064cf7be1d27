"""Writing output files whole or not at all.

Every file solo-sim writes is written under a temporary name of its own beside the target and
renamed over the final name once complete, so a full disk, a kill or a second writer never leaves
a partial file under a final name, and a file from an earlier run stays untouched until its whole
replacement is there. The temporary name carries the process id and a random part, so two
processes writing the same final name never write the same inode.
"""

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError, SoloSimError


class OutputError(SoloSimError):
    """An output file could not be written (disk full, folder gone, read-only): exit 1."""


@contextmanager
def staged(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` for the block to write, renamed to ``path`` if the block
    succeeds and removed if it fails; an ``OSError`` becomes ``OutputError`` naming ``path``."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """``Path.write_bytes``, whole or not at all."""
    with staged(path) as tmp, tmp.open("xb") as f:  # the umask's permissions, unlike mkstemp's
        f.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """``Path.write_text`` in UTF-8, whole or not at all."""
    return write_bytes(path, text.encode("utf-8"))


def check_out_dir(out_dir: str | Path, option: str) -> None:
    """Refuse an output folder that could not be created or written (a file on the path, a
    folder without write permission) without creating anything: a command that works for a
    while before it writes checks its ``option`` first, and a failure then leaves no folder."""
    out_dir = Path(out_dir)
    existing = out_dir
    while not os.path.lexists(existing):  # the nearest part of the path that is there
        existing = existing.parent
    if not existing.is_dir():
        raise InputError(
            f"{option}: cannot create the output folder {out_dir}: {existing} is not a folder"
        )
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "" if existing == out_dir else f" (its folder {existing} is not writable)"
        raise InputError(f"{option}: the output folder {out_dir} is not writable{where}")
