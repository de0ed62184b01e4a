"""Checks the command lines run before any work starts: run names, output paths, the torch device.

``hev-ems`` (train, transfer, evaluate, cycles, study) and ``hev-baselines`` call these on their
arguments first, so a typo or an unwritable folder fails in a second with one line naming the
flag, the problem and the fix (:class:`~hev_sim.configtools.ConfigError`, exit status 2), never
after an hour of training or as a traceback. :func:`describe_os_error` turns an ``OSError`` that
still happens during the work (a disk that fills up) into that one line too.

* :func:`run_name` — a run or study name is one path component: not empty, ``.`` or ``..``, no
  separator, no control or unprintable characters, at most :data:`NAME_MAX_BYTES` bytes;
* :func:`writable_dir` / :func:`writable_file` — an output folder (created if missing) or the
  folder of an output file, probed by creating a temporary file (permission bits alone say
  nothing when running as root, and nothing about a read-only mount);
* :func:`torch_device` — ``cpu``, or ``cuda``/``cuda:N`` when that GPU exists.
"""
from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from hev_sim.configtools import ConfigError
from hev_sim.cycles.cycle import printable_text

NAME_MAX_BYTES = 255
"""Longest file-name component, bytes (POSIX NAME_MAX on Linux ext4/xfs/tmpfs and macOS APFS)."""
DEVICE_TYPES = ("cpu", "cuda")
"""Torch device types the trainer supports (docs: TrainerConfig.device)."""
_HINTS = {errno.ENOSPC: "the disk is full; free some space and rerun the same command (a run "
                        "resumes from its last complete checkpoint pair)",
          errno.EDQUOT: "the disk quota is used up; free some space and rerun the same command",
          errno.EFBIG: "a file grew past the size limit (ulimit -f) or the file system's; "
                       "raise the limit or write elsewhere",
          errno.EROFS: "the file system is read-only; choose a writable folder",
          errno.EACCES: "choose a folder you can write to",
          errno.EPERM: "choose a folder you can write to",
          errno.ENAMETOOLONG: "a name in the path is too long; choose a shorter name",
          errno.ENOTDIR: "a part of the path is a file, not a folder; fix the path"}
"""What to do about the OSErrors a run can meet, by errno."""


def describe_os_error(exc: OSError) -> str:
    """One line for an ``OSError``: the path, the system's reason and what to do."""
    where = f"{exc.filename}: " if exc.filename is not None else ""
    reason = exc.strerror or str(exc) or type(exc).__name__
    hint = _HINTS.get(exc.errno, "check the path and the disk")
    return printable_text(f"{where}{reason}; {hint}")


def run_name(name: str, flag: str = "--name") -> str:
    """``name`` if it is a single path component a run folder can be called; else ConfigError.

    ``../../x``, ``/abs``, ``''`` and ``..`` would write outside ``--runs-dir`` (or into it).
    """
    text = str(name)
    fix = "give a plain folder name such as src_udds"
    if not text.strip() or text in (".", ".."):
        raise ConfigError(f"{flag} {text!r} is not a run name; {fix}")
    bad = next((c for c in ("/", "\\", "\0") if c in text), None)
    if bad is not None:
        raise ConfigError(f"{flag} {printable_text(text)!r} contains {bad!r}: a run name is one "
                          f"folder inside --runs-dir, not a path; {fix}")
    if printable_text(text) != text or text != text.strip():
        raise ConfigError(f"{flag} {printable_text(text)!r} has control, unprintable or "
                          f"surrounding blank characters; {fix}")
    size = len(os.fsencode(text))
    if size > NAME_MAX_BYTES:
        raise ConfigError(f"{flag} is {size} bytes long, over the file-name limit of "
                          f"{NAME_MAX_BYTES}; give a shorter name")
    return text


def _probe(folder: Path, flag: str) -> None:
    """Create and delete a temporary file in ``folder`` (an existing directory)."""
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".hev_write_probe."):
            pass
    except OSError as exc:
        raise ConfigError(f"{flag} {printable_text(str(folder))} is not writable: "
                          f"{describe_os_error(exc)}") from None


def writable_dir(path: str | os.PathLike, flag: str) -> Path:
    """The output folder ``path``, created if missing and checked writable; else ConfigError."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{flag} {printable_text(str(folder))} is a file, not a folder; give "
                          "a folder path")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {printable_text(str(folder))} cannot be created: "
                          f"{describe_os_error(exc)}") from None
    _probe(folder, flag)
    return folder


def writable_file(path: str | os.PathLike, flag: str) -> Path:
    """The output file ``path``: not a folder, its folder writable (created if missing)."""
    target = Path(path)
    if not str(path).strip():
        raise ConfigError(f"{flag} is empty; give a file path")
    if target.is_dir():
        raise ConfigError(f"{flag} {printable_text(str(target))} is a folder; give a file path "
                          f"(e.g. {printable_text(str(target / 'results.json'))})")
    writable_dir(target.parent, f"{flag}'s folder")
    return target


def torch_device(device: str, flag: str = "--device") -> str:
    """``device`` if torch can train on it here (``cpu``, or an existing ``cuda[:N]``)."""
    text = str(device).strip()
    kind, _, index = text.partition(":")
    if kind not in DEVICE_TYPES or (index and not index.isdigit()) or (kind == "cpu" and index):
        raise ConfigError(f"{flag} {printable_text(text)!r} is not a device; use cpu, or cuda "
                          "(cuda:N for GPU N) on a machine with a GPU")
    if kind == "cuda":
        import torch
        count = torch.cuda.device_count() if torch.cuda.is_available() else 0
        if int(index or 0) >= count:
            raise ConfigError(f"{flag} {text}: {'no' if count == 0 else count} CUDA GPU(s) "
                              f"visible here; use --device cpu"
                              + (f" or cuda:0…cuda:{count - 1}" if count else ""))
    return text
