"""File access shared by every reader and writer.

:func:`read_mapping` is the one JSON/YAML reader (scenarios, plans, QGroundControl
files): every way a file can be unusable becomes one line of
:class:`~swarmplan.errors.ScenarioError`.  :func:`atomic_path` is the one writer:
a reader sees the old file or the new one, never half of one.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import ScenarioError

#: File suffixes read as YAML; anything else is read as JSON.
YAML_SUFFIXES = (".yaml", ".yml")


def read_mapping(path: str | Path, what: str = "scenario") -> dict:
    """Read a JSON or YAML file whose top level is a mapping.

    Parameters
    ----------
    path : str or Path
        The file; ``.yaml``/``.yml`` is parsed as YAML, anything else as JSON.
    what : str
        What the file should be, for messages (``"scenario"``, ``"plan"``,
        ``"QGroundControl plan"``).

    Returns
    -------
    dict
        The parsed top level.

    Raises
    ------
    ScenarioError
        One line starting with the path: not found, a directory, unreadable, not
        UTF-8, empty, not valid JSON/YAML (with the line), or not a mapping.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a {what} file") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (not UTF-8)") from None
    except OSError as exc:  # PermissionError included
        raise ScenarioError(f"{path}: cannot read ({exc.strerror or exc.__class__.__name__})") from None
    if not text.strip():
        raise ScenarioError(f"{path}: file is empty")
    if path.suffix.lower() in YAML_SUFFIXES:
        import yaml  # only YAML files need it

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}" if mark else ""
            problem = getattr(exc, "problem", None)
            raise ScenarioError(f"{path}: not valid YAML{where}{': ' + problem if problem else ''}") from None
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ScenarioError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: the top level must be a mapping (is this a {what} file?)")
    return data


def check_output(path: str | Path, inputs=(), option: str = "-o") -> Path:
    """Refuse an output file that cannot or must not be written, before any work.

    Refused: a directory, a device, FIFO or anything else that is not a regular file
    (swarmplan replaces only files, never what sits behind a special file), one of the
    run's ``inputs`` (it would be overwritten), a path whose folder is missing, is a
    file, or is not writable.

    Returns
    -------
    Path, the output path.

    Raises
    ------
    ScenarioError
        One line naming the option and the problem.
    """
    path = Path(path)
    if path.exists() or path.is_symlink():
        if path.is_dir():
            raise ScenarioError(f"{option} {path}: is a directory; give a file name")
        if not path.is_file():
            raise ScenarioError(f"{option} {path}: is not a regular file (a device or FIFO?); "
                                f"swarmplan replaces only regular files")
        for source in inputs:
            if source is not None and Path(source).exists() and path.resolve() == Path(source).resolve():
                raise ScenarioError(f"{option} {path}: is an input of this run; choose another output file")
    parent = path.parent
    if not parent.exists():
        raise ScenarioError(f"{option} {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise ScenarioError(f"{option} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ScenarioError(f"{option} {path}: cannot write in {parent}")
    return path


def check_output_dir(path: str | Path, option: str = "-o") -> Path:
    """Refuse an output folder that cannot be made or written (missing folders are made)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"{option} {path}: is a file, not a folder")
    ancestor = path
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ScenarioError(f"{option} {path}: {ancestor} is a file, not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise ScenarioError(f"{option} {path}: cannot write in {ancestor}")
    return path


@contextlib.contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``.

    On any error (or Ctrl-C) the temporary file is removed and ``path`` is untouched.
    ``suffix`` defaults to the target's, so writers that pick a format from the file
    name (matplotlib, Pillow) still do.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix,
                               dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
