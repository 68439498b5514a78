r"""Output folders that never mix two runs.

Every ``potnav`` command that writes files (``demo``, ``simulate --out``,
``certify``, ``kbounds``, ``report --out``, ``fuzz --out``, ``bench --out``)
writes them through :func:`output_folder`:

1. before any work, the target is checked (:func:`check_output_folder`): a file
   in the way, or an existing non-empty folder that is not a potnav output folder,
   is an :class:`~potnav.errors.InputError`; a parent that cannot be written fails
   when the temporary folder is made, also before any work;
2. the command writes into a fresh temporary folder beside the target
   (``.<name>.tmp-XXXX``);
3. on success the manifest :data:`MANIFEST` (command, potnav version, the files
   written) is added and the folder is swapped in: the old run is renamed aside,
   the new one renamed into place, the old one removed (an existing empty folder
   is kept and the files are moved into it, the manifest last).  On an error or an
   interrupt the temporary folder is removed and the old run is left untouched.

A folder is recognised as ours by its manifest.  Folders and files get the
modes a plain ``mkdir`` and ``open`` would give (``0777`` and ``0666`` less the
umask), not the private ``0700`` of :func:`tempfile.mkdtemp`.

Examples
--------
>>> import pathlib, tempfile
>>> root = pathlib.Path(tempfile.mkdtemp())
>>> with output_folder(root / "run", command="potnav doc") as tmp:
...     _ = (tmp / "a.txt").write_text("first")
>>> with output_folder(root / "run", command="potnav doc") as tmp:
...     _ = (tmp / "b.txt").write_text("second")
>>> sorted(p.name for p in (root / "run").iterdir())
['.potnav-run.json', 'b.txt']
>>> sorted(p.name for p in root.iterdir())
['run']
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

from potnav.errors import FormatError, InputError

__all__ = ["MANIFEST", "output_folder", "check_output_folder", "is_output_folder", "read_manifest", "add_to_manifest",
           "current_umask", "potnav_version"]

log = logging.getLogger(__name__)

#: The file that marks a folder as a potnav run and lists what the run wrote.
MANIFEST = ".potnav-run.json"
_FORMAT = "potnav.run"


def current_umask() -> int:
    """Return the process's umask (read without changing it for longer than one call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def potnav_version() -> str:
    """Return the installed potnav version (``"unknown"`` when the package metadata is missing)."""
    from importlib import metadata

    try:
        return metadata.version("potnav")
    except metadata.PackageNotFoundError:
        return "unknown"


def read_manifest(folder) -> dict | None:
    """Return the manifest of ``folder`` as a dict, or ``None`` if it has none that parses.

    Parameters
    ----------
    folder : path-like
        The folder.

    Returns
    -------
    dict or None
        The manifest, or ``None`` when there is none or it does not parse.
    """
    from potnav.textio import parse_json, read_text

    path = Path(folder) / MANIFEST
    try:
        doc = parse_json(read_text(path, what="run manifest"), source=str(path))
    except (OSError, FormatError):
        return None
    return doc if isinstance(doc, dict) and doc.get("format") == _FORMAT else None


def is_output_folder(folder) -> bool:
    """Whether ``folder`` is a folder that a potnav command wrote (it has a valid manifest).

    Parameters
    ----------
    folder : path-like
        Any path (a file or a missing path is not an output folder).

    Returns
    -------
    bool
        True when it is a folder with a manifest that parses.
    """
    return Path(folder).is_dir() and read_manifest(folder) is not None


def add_to_manifest(folder, names) -> bool:
    """Add the files ``names`` (written in place into ``folder``) to its manifest, if it has one.

    Returns whether there was a manifest.

    Parameters
    ----------
    folder : path-like
        An output folder written by a potnav command.
    names : iterable of str
        File names inside ``folder``, written there in place.

    Returns
    -------
    bool
        Whether there was a manifest (only then are the names added).
    """
    folder = Path(folder)
    doc = read_manifest(folder)
    if doc is None:
        return False
    doc["files"] = sorted(set(doc.get("files", [])) | set(names))
    from reports.io import atomic_write_text

    atomic_write_text(folder / MANIFEST, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return True


def check_output_folder(path) -> Path:
    """Check that ``path`` may receive a run's output; return it as a Path.

    It may be missing, an empty folder, or a potnav output folder (which a run replaces).

    Parameters
    ----------
    path : path-like
        The ``--out`` folder of a run.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        A file (or anything that is not a folder) is in the way; a non-empty folder
        that is not a potnav output folder.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise InputError(f"output folder {path} is a file (or not a folder); choose another --out")
        if any(path.iterdir()) and not is_output_folder(path):
            raise InputError(f"output folder {path} is not empty and not a potnav output folder "
                             f"(no {MANIFEST}); empty it or choose another --out")
    return path


def _files(folder: Path) -> list[str]:
    return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())


def _fix_modes(folder: Path, umask: int) -> None:
    """Give ``folder`` and the folders inside it mode ``0777 & ~umask``."""
    for d in [folder, *(p for p in folder.rglob("*") if p.is_dir())]:
        os.chmod(d, 0o777 & ~umask)


@contextlib.contextmanager
def _no_sigint() -> Iterator[None]:
    """Hold SIGINT back (in the main thread) so that a swap is never left half done."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a pending SIGINT is raised here, after the swap


def _swap_in(tmp: Path, final: Path) -> None:
    """Rename ``tmp`` to ``final``; an old ``final`` is renamed aside first and removed after."""
    with _no_sigint():
        _swap(tmp, final)


def _swap(tmp: Path, final: Path) -> None:
    if not final.exists():
        os.rename(tmp, final)
        return
    if not any(final.iterdir()):  # an empty folder (perhaps a shell's cwd) is kept: the files move in, manifest last
        for entry in sorted(tmp.iterdir(), key=lambda p: p.name == MANIFEST):
            os.rename(entry, final / entry.name)
        tmp.rmdir()
        return
    aside = Path(tempfile.mkdtemp(dir=final.parent, prefix=f".{final.name}.old-"))
    os.rename(final, aside)  # onto the empty folder just made: atomic on POSIX
    try:
        os.rename(tmp, final)
    except BaseException:
        os.rename(aside, final)
        raise
    shutil.rmtree(aside, ignore_errors=True)


@contextlib.contextmanager
def output_folder(path, *, command: str) -> Iterator[Path]:
    """Write a run's files into a temporary folder and swap it in as ``path`` on success.

    Parameters
    ----------
    path : path-like
        The output folder (``--out``).
    command : str
        The command line recorded in the manifest.

    Yields
    ------
    pathlib.Path
        The temporary folder to write into (beside ``path``).

    Raises
    ------
    InputError
        See :func:`check_output_folder` (raised before the block runs).
    OSError
        The parent folder cannot be created or written (before the block runs).
    """
    final = Path(os.path.abspath(check_output_folder(path)))  # "run/..", "." named as the folders they are
    if not final.name:
        raise InputError(f"cannot use {path} as an output folder; choose another --out")
    parent = final.parent
    parent.mkdir(parents=True, exist_ok=True)
    umask = current_umask()
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{final.name}.tmp-"))
    try:
        yield tmp
        manifest = {"format": _FORMAT, "version": 1, "command": command, "potnav_version": potnav_version(),
                    "files": _files(tmp)}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        _fix_modes(tmp, umask)
        check_output_folder(final)  # nothing else took the place meanwhile
        _swap_in(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    log.info("wrote %d files into %s", len(manifest["files"]), path)
