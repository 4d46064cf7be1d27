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

from .errors import SoloSimError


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
