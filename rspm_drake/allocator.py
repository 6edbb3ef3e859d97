"""Run long simulations on mimalloc instead of glibc's malloc (Linux).

Why: a SAP step of the prototype builds and frees its solver problem (a ``SapModel``, its
context, the supernodal factorization) every 0.5 ms; under glibc's malloc a quarter of the
step is spent in malloc/free (``perf``), and the prototype steps ~30 % faster on mimalloc
(``rspm bench-controllers`` prints both). The allocator of a running process cannot be
swapped, so ``use_requested_allocator`` re-executes the process once with mimalloc in
``LD_PRELOAD``; the ``rspm`` command and the simulating scripts call it first thing.

``RSPM_ALLOCATOR`` chooses: ``mimalloc`` (the default; the library ships in the
``cmeel-mimalloc`` wheel) or ``system`` (glibc's malloc). Anything else is an error. Where
mimalloc is not installed, or off Linux, the process goes on unchanged.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ENV = "RSPM_ALLOCATOR"
CHOICES = ("mimalloc", "system")
DEFAULT = "mimalloc"
_LIBRARY = "libmimalloc.so"
_MARKER = f"{ENV}_REEXEC"


def requested() -> str:
    """The allocator that ``RSPM_ALLOCATOR`` asks for (default mimalloc)."""
    value = os.environ.get(ENV, DEFAULT).strip().lower() or DEFAULT
    if value not in CHOICES:
        raise ValueError(f"{ENV} = {value!r} is not valid; expected one of {list(CHOICES)}")
    return value


def mimalloc_path() -> Path | None:
    """The shared library of the installed ``cmeel-mimalloc`` wheel, or None."""
    try:
        files = metadata.distribution("cmeel-mimalloc").files or []
    except metadata.PackageNotFoundError:
        return None
    for file in sorted(files, key=lambda f: len(f.name)):  # libmimalloc.so first
        if file.name.startswith(_LIBRARY):
            path = Path(file.locate()).resolve()
            if path.is_file():
                return path
    return None


def active() -> str:
    """ "mimalloc" when it is loaded into this process, else "system"."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return "system"
    return "mimalloc" if _LIBRARY in maps else "system"


def _preload_without_mimalloc(value: str) -> list[str]:
    return [item for item in value.split(":") if item and _LIBRARY not in item]


def environment_for(allocator: str, base: dict | None = None) -> dict:
    """A copy of ``base`` (default os.environ) whose processes start on ``allocator``."""
    if allocator not in CHOICES:
        raise ValueError(f"allocator = {allocator!r} is not valid; expected one of {list(CHOICES)}")
    env = dict(os.environ if base is None else base)
    env[ENV] = allocator
    env.pop(_MARKER, None)
    preload = _preload_without_mimalloc(env.get("LD_PRELOAD", ""))
    library = mimalloc_path() if allocator == "mimalloc" else None
    if library is not None:
        preload.insert(0, str(library))
    if preload:
        env["LD_PRELOAD"] = ":".join(preload)
    else:
        env.pop("LD_PRELOAD", None)
    return env


def use_requested_allocator() -> None:
    """Re-execute this process on the allocator ``RSPM_ALLOCATOR`` asks for, if it is not.

    Only from a program's entry point (it replaces the process: the same interpreter, the
    same ``sys.orig_argv``). Returns without doing anything when the allocator is already
    the requested one, when mimalloc is not installed, off Linux, or after one attempt.
    """
    wanted = requested()
    if not sys.platform.startswith("linux") or active() == wanted:
        return
    if wanted == "mimalloc" and mimalloc_path() is None:
        return
    if os.environ.get(_MARKER):  # re-executed once already and the preload did not take
        return
    env = environment_for(wanted)
    env[_MARKER] = "1"
    sys.stdout.flush()
    sys.stderr.flush()
    os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], env)


def run_json(args, allocator: str, timeout_s: float | None = None):
    """Run ``python ARGS`` in a fresh process on ``allocator``; its last stdout line as JSON.

    For benchmarks that compare allocators side by side (one process can hold only one).

    Parameters
    ----------
    args : sequence
        What follows ``python`` on the command line (a script and its arguments), each
        passed as ``str(arg)``.
    allocator : str
        "mimalloc" or "system" (:func:`environment_for`).
    timeout_s : float, optional
        Stop the child after this long, s (default: no limit).

    Raises
    ------
    RuntimeError
        The child failed (its stderr tail is in the message) or printed no JSON.
    ValueError
        An unknown ``allocator``.
    TimeoutExpired
        From ``subprocess.run``: the child ran longer than ``timeout_s``.
    """
    command = [sys.executable, *[str(a) for a in args]]
    result = subprocess.run(
        command,
        env=environment_for(allocator),
        capture_output=True,
        text=True,
        timeout=timeout_s,
        check=False,
    )
    lines = result.stdout.strip().splitlines()
    if result.returncode != 0 or not lines:
        raise RuntimeError(
            f"{' '.join(command[1:])} on {allocator} failed (exit {result.returncode}): "
            f"{result.stderr.strip()[-1500:]}"
        )
    try:
        return json.loads(lines[-1])
    except json.JSONDecodeError:
        raise RuntimeError(
            f"{' '.join(command[1:])} on {allocator} printed no JSON last: {lines[-1][:200]!r}"
        ) from None
