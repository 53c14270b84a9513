"""Verified-atomic files: written under a temporary name, checked, then renamed into place.

Every artefact hypermd writes (exported models, stage checkpoints, stage-1
store entries, meshes) goes through :func:`atomic_write`: the bytes land in a
temporary file beside the destination, are flushed to disk, read back and
verified, and only then replace the destination with one ``os.replace``. A
kill at any moment leaves either the old file or the new one, never half of
one, under the real name.

Torch files (``.pt`` model files and ``.ckpt`` checkpoints, both zip archives
written by ``torch.save``) also carry a *seal*: the sha256 of the whole file
is stored in the zip archive's own comment field (the end-of-central-directory
record, which zip readers including ``torch.load`` ignore), so the check
travels inside the file however it is named or wherever it is copied::

    <zip archive as torch.save wrote it, comment length set to 79>
    HYPERMD-SHA256:<64 hex digits of sha256 of every byte before this comment>

:func:`read_sealed` recomputes the hash before anything is unpickled: a byte
flipped anywhere (tensor data, pickle, zip headers, padding, the seal itself)
or a file cut at any length is refused with :class:`IntegrityError`. Why not
a hash of the payload's tensors inside the pickle: ``torch.load`` ignores
most bytes of the archive (padding, timestamps, unused header fields), and
1184 of 2085 single-bit flips of a small test file loaded unchanged while 230
loaded *changed* values without any error; only a hash of every byte sees
all of them.

Checkpoints that Lightning writes during training (``last.ckpt``,
``best-*.ckpt``) get the same seal through :class:`SealedCheckpointIO`, the
checkpoint plugin ``fit`` gives its trainers; a file without a seal (written
by an older hypermd, or by plain ``torch.save``) is *unsealed*, and each
reader decides whether it may fall back to a successful ``weights_only``
load (see :func:`read_sealed`).

:func:`exclusive` serializes read-modify-write updates between processes (an
advisory ``flock`` on a lock file beside what is updated): the zoo index, and
an evaluation run folder's tables, ``run.json`` and report.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

MAGIC = b"HYPERMD-SHA256:"
SEAL_LENGTH = len(MAGIC) + 64
_EOCD = b"PK\x05\x06"  # zip end-of-central-directory signature; the record is 22 bytes + comment


class IntegrityError(ValueError):
    """A file that is truncated, corrupted or not what it claims to be; the message names the file."""


def sha256_of(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks (zoo index entries, training-source fingerprints)."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


try:
    import fcntl
except ImportError:  # Windows: no advisory locks; parallel writers are not supported there
    fcntl = None  # type: ignore[assignment]


@contextlib.contextmanager
def exclusive(lock_file: str | os.PathLike) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``lock_file`` (created if missing) for the block; a no-op without ``fcntl``."""
    with open(lock_file, "a+") as handle:
        if fcntl is not None:
            fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            if fcntl is not None:
                fcntl.flock(handle, fcntl.LOCK_UN)


def _tmp_name(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp{os.getpid()}")


def atomic_write(path: str | os.PathLike, data: bytes | str, verify: Callable[[Path], None] | None = None) -> Path:
    """Write ``data`` to ``path`` atomically: temporary file, fsync, read-back check, ``verify(tmp)``, rename.

    The read-back compares the file with ``data`` byte for byte; ``verify``
    may check more (e.g. that the file loads). Any failure removes the
    temporary file and leaves ``path`` as it was.
    """
    path = Path(path)
    raw = data.encode() if isinstance(data, str) else bytes(data)
    tmp = _tmp_name(path)
    try:
        with open(tmp, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        if tmp.read_bytes() != raw:
            raise IntegrityError(f"{path}: the written file does not read back as written (disk full or failing?)")
        if verify is not None:
            verify(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _eocd_offset(data: bytes) -> int | None:
    """Offset of the zip end-of-central-directory record whose comment ends exactly at the end of ``data``."""
    start = max(0, len(data) - 22 - 0xFFFF)
    at = data.rfind(_EOCD, start)
    while at >= 0:
        if len(data) - at >= 22 and at + 22 + int.from_bytes(data[at + 20 : at + 22], "little") == len(data):
            return at
        at = data.rfind(_EOCD, start, at)
    return None


def seal(data: bytes) -> bytes:
    """A torch zip file's bytes with the sha256 seal in the zip comment (see the module docstring)."""
    at = _eocd_offset(data)
    if at is None or int.from_bytes(data[at + 20 : at + 22], "little") != 0:
        raise ValueError("seal() needs a zip archive without a comment (as torch.save writes it)")
    body = bytearray(data)
    body[at + 20 : at + 22] = SEAL_LENGTH.to_bytes(2, "little")
    return bytes(body) + MAGIC + hashlib.sha256(body).hexdigest().encode()


def seal_state(data: bytes) -> str:
    """``"sealed"`` (seal present and matching), ``"unsealed"`` (a zip without a comment), else the problem."""
    at = _eocd_offset(data)
    if at is None:
        return "truncated or not a torch file (no zip end record)"
    length = int.from_bytes(data[at + 20 : at + 22], "little")
    if length == 0:
        return "unsealed"
    comment = data[at + 22 :]
    if length != SEAL_LENGTH or not comment.startswith(MAGIC):
        return "its integrity seal is damaged"
    if hashlib.sha256(data[: at + 22]).hexdigest().encode() != comment[len(MAGIC) :]:
        return "corrupted: the sha256 of its bytes does not match its seal (a changed or truncated file)"
    return "sealed"


def read_sealed(path: str | os.PathLike, allow_unsealed: bool = False) -> bytes:
    """The bytes of a sealed torch file, verified; :class:`IntegrityError` naming the file otherwise.

    ``allow_unsealed`` lets a file without any seal through (an older
    hypermd's file); a file whose seal exists but does not match is always
    refused.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise IntegrityError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if not data:
        raise IntegrityError(f"{path}: file is empty")
    state = seal_state(data)
    if state == "sealed" or (state == "unsealed" and allow_unsealed):
        return data
    if state == "unsealed":
        raise IntegrityError(f"{path}: has no integrity seal (written by an older hypermd or by plain torch.save), so it cannot be verified")
    raise IntegrityError(f"{path}: {state}")


def torch_bytes(obj: Any) -> bytes:
    """``torch.save(obj)`` as sealed bytes."""
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return seal(buffer.getvalue())


def load_torch_bytes(data: bytes, path: str | os.PathLike) -> Any:
    """``torch.load(weights_only=True)`` of verified bytes; a refused or broken payload is an :class:`IntegrityError`."""
    import torch

    try:
        return torch.load(io.BytesIO(data), map_location="cpu", weights_only=True)
    except Exception as exc:  # pickled code refused by weights_only, broken archive
        raise IntegrityError(f"{path}: not loadable with weights_only ({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''})") from None


def save_torch(obj: Any, path: str | os.PathLike) -> Path:
    """``torch.save`` ``obj`` to ``path`` sealed and atomically, verified by reading it back through the seal."""

    def verify(tmp: Path) -> None:
        read_sealed(tmp)

    return atomic_write(path, torch_bytes(obj), verify)


def load_torch(path: str | os.PathLike, allow_unsealed: bool = False) -> Any:
    """The verified content of a torch file written by :func:`save_torch` (``weights_only``, on the CPU)."""
    return load_torch_bytes(read_sealed(path, allow_unsealed), path)


def check_torch_file(path: str | os.PathLike, allow_unsealed: bool = False) -> str | None:
    """None if ``path`` is a usable torch file (sealed, or unsealed and ``allow_unsealed`` and loadable), else why not."""
    try:
        load_torch(path, allow_unsealed)
    except IntegrityError as exc:
        return str(exc)
    return None


def _sealed_checkpoint_io() -> type:
    # Built on first use: importing Lightning takes seconds, and denoise, score and the evaluate workers never need it.
    from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO

    class SealedCheckpointIO(TorchCheckpointIO):
        """Lightning checkpoint plugin: every checkpoint written sealed and atomically, verified when loaded.

        ``fit`` passes it to its trainers, so ``last.ckpt``, ``best-*.ckpt`` and
        ``final.ckpt`` are all sealed. Loading (resuming from ``last.ckpt``)
        refuses a file whose seal does not match; an unsealed file is accepted
        only if it loads with ``weights_only``.
        """

        def save_checkpoint(self, checkpoint: dict[str, Any], path: str | os.PathLike, storage_options: Any | None = None) -> None:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            save_torch(checkpoint, path)

        def load_checkpoint(self, path: str | os.PathLike, map_location: Any = None, weights_only: bool | None = None) -> dict[str, Any]:
            return load_torch(path, allow_unsealed=True)

    SealedCheckpointIO.__module__, SealedCheckpointIO.__qualname__ = __name__, "SealedCheckpointIO"
    return SealedCheckpointIO


def __getattr__(name: str) -> Any:
    """``SealedCheckpointIO`` is created when first asked for (PEP 562), so importing this module stays light."""
    if name == "SealedCheckpointIO":
        cls = globals()[name] = _sealed_checkpoint_io()
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
