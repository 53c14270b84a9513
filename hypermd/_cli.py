"""Shared plumbing of the command-line tools: one error boundary, one-line errors, exit code 2.

Every CLI (``denoise``, ``noise``, ``score`` through :func:`guarded`;
``prepare``, ``fit`` and ``evaluate``, Hydra apps, through :func:`guard` and
:func:`hydra_entry`) turns a bad input into one line on stderr::

    error: <file or option>: <what is wrong>

and exit code 2 (argparse's own code for usage errors). The errors that mean
"bad input" are :class:`~hypermd.geometry.MeshError`, ``ValueError`` (which
covers the zoo, model-file and integrity errors) and ``OSError``; anything
else is a bug and is reported as ``error: internal error ...`` with exit
code 1. ``--debug`` (or ``HYPERMD_DEBUG=1`` in the environment) lets the
exception through with its traceback instead.
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from .geometry import MeshError, load_mesh

#: The exceptions that mean "bad input" (exit code 2); anything else is a bug (exit code 1).
BAD_INPUT = (MeshError, ValueError, OSError, KeyError)
EXIT_BAD_INPUT = 2
EXIT_INTERNAL = 1
DEBUG_ENV = "HYPERMD_DEBUG"
DEBUG_FLAG = "--debug"


def fail(message: str) -> NoReturn:
    """Print ``error: message`` on stderr and exit with code 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(EXIT_BAD_INPUT)


def debug_enabled() -> bool:
    """Whether tracebacks are wanted (``HYPERMD_DEBUG`` set to anything but ``""``/``0``)."""
    return os.environ.get(DEBUG_ENV, "") not in ("", "0")


def describe(exc: BaseException) -> str:
    """The one-line message of a bad-input exception: ``<file>: <problem>`` where the exception knows the file."""
    if isinstance(exc, OSError) and not isinstance(exc, MeshError):
        what = exc.strerror or str(exc)
        return f"{exc.filename}: {what}" if exc.filename else what
    text = str(exc).strip().strip("'\"")  # KeyError quotes its message
    return text.splitlines()[0] if text else type(exc).__name__


def _report(exc: BaseException) -> NoReturn:
    if isinstance(exc, BAD_INPUT):
        fail(describe(exc))
    print(f"error: internal error ({type(exc).__name__}: {describe(exc)}); rerun with {DEBUG_FLAG} for the traceback", file=sys.stderr)
    raise SystemExit(EXIT_INTERNAL)


def guard(work: Callable[[], Any], debug: bool | None = None) -> Any:
    """Run ``work()``; a failure becomes one line and an exit code, unless debugging (default: :func:`debug_enabled`)."""
    try:
        return work()
    except Exception as exc:  # the boundary: nothing escapes as a traceback
        if debug or (debug is None and debug_enabled()):
            raise
        _report(exc)


def guarded(main: Callable[[list[str]], int]) -> Callable[[list[str] | None], int]:
    """Decorate an argparse ``main(argv)``: ``--debug`` switches tracebacks on, every failure goes through :func:`guard`."""

    @functools.wraps(main)
    def wrapper(argv: list[str] | None = None) -> int:
        args = list(sys.argv[1:] if argv is None else argv)
        debug = DEBUG_FLAG in args or debug_enabled()
        args = [a for a in args if a != DEBUG_FLAG]
        return guard(lambda: main(args), debug)

    return wrapper


def hydra_entry(main: Callable[[], Any]) -> None:
    """Run a ``@hydra.main`` app as a CLI: ``--debug`` is taken out of ``sys.argv``, Hydra's config errors exit 2.

    Hydra itself reports a configuration it cannot compose (an unknown
    override, a missing config group option) in a few lines without a
    traceback and exit code 1; that is a usage error, so it becomes code 2
    like every other bad input. Errors inside the app go through :func:`guard`.
    """
    saved = {k: os.environ.get(k) for k in (DEBUG_ENV, "HYDRA_FULL_ERROR")}
    if DEBUG_FLAG in sys.argv[1:]:
        sys.argv = [sys.argv[0], *(a for a in sys.argv[1:] if a != DEBUG_FLAG)]
        os.environ[DEBUG_ENV] = "1"  # read by guard() inside the app
        os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    try:
        main()
    except SystemExit as exc:
        if exc.code == 1:
            raise SystemExit(EXIT_BAD_INPUT) from None
        raise
    finally:
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value


def read_mesh(path: str):
    """:func:`~hypermd.geometry.load_mesh`, turning a :class:`MeshError` into a one-line exit."""
    try:
        return load_mesh(path)
    except MeshError as exc:
        fail(str(exc))


def check_output(input_path: str | None, output_path: str) -> None:
    """Refuse an output location before any work is done.

    Refused: the input itself (also through another path or a hard link), an
    unknown suffix, an existing directory, a folder that does not exist or is
    a regular file, a folder that cannot be written (probed by creating and
    removing a temporary file there, which is what the writer will do).
    """
    from .geometry import SUPPORTED_SUFFIXES

    dst = Path(output_path)
    if input_path is not None:
        src = Path(input_path)
        if dst.exists() and src.exists() and (dst.resolve() == src.resolve() or os.path.samefile(dst, src)):
            fail(f"{output_path}: output equals the input; refusing to overwrite the input mesh")
    if dst.is_dir():
        fail(f"{output_path}: is an existing directory, not a mesh file name")
    if dst.suffix.lower() not in SUPPORTED_SUFFIXES:
        fail(f"{output_path}: unsupported output format {dst.suffix!r} (expected one of {', '.join(SUPPORTED_SUFFIXES)})")
    check_output_folder(output_path)


def check_output_folder(output_path: str | os.PathLike) -> None:
    """Refuse an output whose folder is missing, is a regular file, or cannot be written into."""
    dst = Path(output_path)
    parent = dst.parent
    for above in (parent, *parent.parents):  # a regular file anywhere above: "under a regular file"
        if above.exists():
            if not above.is_dir():
                fail(f"{output_path}: {str(above)!r} is a regular file, not a folder")
            break
    if not parent.exists():
        fail(f"{output_path}: output folder {str(parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{dst.name}.", suffix=".probe", dir=parent)
    except OSError as exc:
        fail(f"{output_path}: cannot write into folder {str(parent)!r} ({exc.strerror or exc})")
    os.close(fd)
    os.unlink(probe)


def number_in_range(
    name: str,
    value: float | int | None,
    low: float | None = None,
    high: float | None = None,
    *,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    """Refuse a numeric option outside its range (NaN and infinities included); the message gives the range."""
    if value is None:
        return
    def show(bound: float) -> str:
        return str(bound) if isinstance(bound, int) else f"{bound:g}"

    lo = "(-inf" if low is None else ("(" if low_open else "[") + show(low)
    hi = "inf)" if high is None else show(high) + (")" if high_open else "]")
    ok = isinstance(value, int) or math.isfinite(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value < high if high_open else value <= high
    if not ok:
        fail(f"{name} must lie in {lo}, {hi}, got {value}")


def check_device(name: str | None) -> None:
    """Refuse a ``--device`` that cannot run the net: unparsable, ``meta``, or CUDA/MPS not present."""
    if name is None:
        return
    import torch

    try:
        dev = torch.device(name)
    except (RuntimeError, ValueError) as exc:
        fail(f"--device {name!r}: {describe(exc)}")
    if dev.type not in ("cpu", "cuda", "mps"):
        fail(f"--device {name}: cannot run a mesh denoiser on a {dev.type!r} device (use cpu, cuda or cuda:N)")
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            fail(f"--device {name}: CUDA is not available on this machine")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            fail(f"--device {name}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    if dev.type == "mps" and not (getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()):
        fail(f"--device {name}: MPS is not available on this machine")


class Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line with exit code 2 (argparse's own code); knows ``--debug``."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.add_argument(DEBUG_FLAG, action="store_true", help=f"show the Python traceback of an error (or set {DEBUG_ENV}=1)")

    def error(self, message: str) -> NoReturn:
        self.print_usage(sys.stderr)
        fail(message)
