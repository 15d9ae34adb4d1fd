"""File access shared by every reader and writer.

:func:`read_mapping` is the one JSON/YAML reader (scenarios, plans, QGroundControl
files): every way a file can be unusable becomes one line of
:class:`~swarmplan.errors.ScenarioError`.  :func:`atomic_path` is the one writer:
a reader sees the old file or the new one, never half of one; :func:`staged_folder`
writes a set of files (an export, a report) into a folder all or nothing, and
:func:`check_output` refuses outputs that would replace an input or a non-file.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import shutil
import stat
import sys
import tempfile
from pathlib import Path
from typing import Iterator

from .errors import ScenarioError, brief

#: File suffixes read as YAML; anything else is read as JSON.
YAML_SUFFIXES = (".yaml", ".yml")


#: The largest input file read, in bytes (256 MiB; the biggest plans of 256-vehicle
#: swarms are tens of MB).  Larger files are refused before they are read.
MAX_INPUT_BYTES = 256 * 2**20
#: The deepest nesting of lists and mappings in an input (a scenario needs 7 levels).
MAX_DEPTH = 64
#: YAML aliases may add at most this many values beyond twice the file's own (an alias
#: bomb of a few lines would otherwise expand to billions).
MAX_ALIAS_GROWTH = 100_000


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
        One line starting with the path: not found, a directory, not a regular file
        (a device or FIFO is never read), larger than :data:`MAX_INPUT_BYTES`,
        unreadable, not UTF-8, empty, not valid JSON/YAML (with the line), nested
        deeper than :data:`MAX_DEPTH`, a number of thousands of digits, YAML aliases
        that expand beyond :data:`MAX_ALIAS_GROWTH`, or not a mapping.
    """
    path = Path(path)
    text = _read_text(path, what)
    if not text.strip():
        raise ScenarioError(f"{path}: file is empty")
    try:
        if path.suffix.lower() in YAML_SUFFIXES:
            data = _parse_yaml(path, text)
        else:
            try:
                data = json.loads(text, object_pairs_hook=lambda pairs: _unique(path, pairs))
            except json.JSONDecodeError as exc:
                raise ScenarioError(f"{path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
            _check_depth(path, data)
    except RecursionError:
        raise ScenarioError(f"{path}: nested more than {MAX_DEPTH} levels deep") from None
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise ScenarioError(_value_problem(path, text, exc)) from None
    if not isinstance(data, dict):
        raise ScenarioError(f"{path}: the top level must be a mapping (is this a {what} file?)")
    return data


def _unique(path: Path, pairs: list) -> dict:
    """A JSON object's pairs as a dict, refusing a key given twice (JSON would keep the
    last silently: a second ``keep_out`` list would drop the first's islands)."""
    out = dict(pairs)
    if len(out) != len(pairs):
        seen: set = set()
        twice = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise ScenarioError(f"{path}: the key {twice!r} appears twice in one object; give it once")
    return out


def _read_text(path: Path, what: str) -> str:
    """The file's text, refusing what is not a regular file of sane size (before opening
    it: opening a FIFO waits for a writer, reading /dev/zero never ends)."""
    try:
        info = path.stat()
        if stat.S_ISDIR(info.st_mode):
            raise ScenarioError(f"{path}: is a directory, not a {what} file")
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{path}: is not a regular file (a device or FIFO?); give a {what} file")
        if info.st_size > MAX_INPUT_BYTES:
            raise ScenarioError(f"{path}: larger than {MAX_INPUT_BYTES:,} bytes; not read")
        with path.open("rb") as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)  # the file may have grown since stat()
        if len(data) > MAX_INPUT_BYTES:
            raise ScenarioError(f"{path}: larger than {MAX_INPUT_BYTES:,} bytes; not read")
        return data.decode("utf-8-sig")  # a byte-order mark is dropped, in JSON as in YAML
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a {what} file") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a text file (not UTF-8)") from None
    except OSError as exc:  # PermissionError included
        raise ScenarioError(f"{path}: cannot read ({exc.strerror or exc.__class__.__name__})") from None


def _parse_yaml(path: Path, text: str):
    import yaml  # only YAML files need it

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(text)  # libyaml if present: faster, and
    try:                                                          # it limits nesting itself
        node = loader.get_single_node()
        if node is None:
            return None
        _check_nodes(path, node)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        problem = getattr(exc, "problem", None)
        if problem and "nesting depth" in problem:
            raise ScenarioError(f"{path}: nested more than {MAX_DEPTH} levels deep") from None
        raise ScenarioError(f"{path}: not valid YAML{where}{': ' + problem if problem else ''}") from None
    finally:
        loader.dispose()


def _check_nodes(path: Path, root) -> None:
    """Refuse a YAML node graph nested too deep, with an alias to itself, or whose
    aliases expand to more than :data:`MAX_ALIAS_GROWTH` values beyond twice its own.

    Sizes and heights are counted once per node (an alias reuses the count), so the
    check takes time in proportion to the file, not to what the aliases expand to.
    """
    import yaml

    def children(node) -> list:
        if isinstance(node, yaml.SequenceNode):
            return list(node.value)
        if isinstance(node, yaml.MappingNode):
            return [n for pair in node.value for n in pair]
        return []

    deep = ScenarioError(f"{path}: nested more than {MAX_DEPTH} levels deep")
    counted: dict[int, tuple[int, int]] = {}  # id(node) -> (values once expanded, height)
    on_path: set[int] = set()
    stack = [(root, 1, False)]
    while stack:
        node, depth, done = stack.pop()
        key = id(node)
        if done:
            kids = [counted[id(k)] for k in children(node)]
            counted[key] = (1 + sum(n for n, _ in kids), 1 + max((h for _, h in kids), default=0))
            if counted[key][1] > MAX_DEPTH:  # nesting built from aliases of shallow parts
                raise deep
            on_path.discard(key)
        elif key in on_path:
            raise ScenarioError(f"{path}: a YAML alias refers to a value that contains it")
        elif key not in counted:  # else an alias of a node already counted
            if depth > MAX_DEPTH:
                raise deep
            if isinstance(node, yaml.MappingNode):  # a key given twice: YAML keeps the last silently
                seen: set = set()
                for k, _ in node.value:
                    if isinstance(k, yaml.ScalarNode) and k.tag != "tag:yaml.org,2002:merge":
                        if k.value in seen:
                            raise ScenarioError(f"{path}: the key {k.value!r} appears twice in one mapping "
                                                f"(line {k.start_mark.line + 1}); give it once")
                        seen.add(k.value)
            on_path.add(key)
            stack.append((node, depth, True))
            stack.extend((k, depth + 1, False) for k in children(node))
    expanded = counted[id(root)][0]
    if expanded > 2 * len(counted) + MAX_ALIAS_GROWTH:
        raise ScenarioError(f"{path}: YAML aliases expand {len(counted):,} values to {expanded:,}; "
                            f"at most {MAX_ALIAS_GROWTH:,} more than twice the file's own are allowed")


def _check_depth(path: Path, data) -> None:
    """Refuse parsed JSON nested deeper than :data:`MAX_DEPTH` (lists and mappings)."""
    stack = [(data, 1)] if isinstance(data, (dict, list)) else []
    while stack:
        value, depth = stack.pop()
        if depth > MAX_DEPTH:
            raise ScenarioError(f"{path}: nested more than {MAX_DEPTH} levels deep")
        kids = value.values() if isinstance(value, dict) else value
        stack.extend((k, depth + 1) for k in kids if isinstance(k, (dict, list)))


def _value_problem(path: Path, text: str, exc: ValueError) -> str:
    """A parser's ValueError as one line: mostly integers of thousands of digits, which
    Python refuses to convert (``sys.get_int_max_str_digits``)."""
    limit = sys.get_int_max_str_digits() if hasattr(sys, "get_int_max_str_digits") else 4300
    long_number = re.search(rf"\d{{{limit + 1},}}", text) if limit else None
    if long_number is not None:
        line = text.count("\n", 0, long_number.start()) + 1
        return f"{path}: a number has too many digits (line {line}: {len(long_number.group()):,} digits)"
    return f"{path}: not a valid value ({brief(str(exc))})"


def check_output(path: str | Path, inputs=(), option: str = "-o") -> Path:
    """Refuse an output file that cannot or must not be written, before any work.

    Refused: a directory, a symbolic link, a device, FIFO or anything else that is
    not a regular file (swarmplan replaces only its own kind of file, never what sits
    behind a link or a special file), a read-only file (no write permission bits: the
    user protected it), one of the run's ``inputs`` or a file inside an input folder
    (it would be overwritten; compared as files, so other spellings, symbolic or hard
    links and case-insensitive disks are caught), a path whose folder is missing, is a
    file, or is not writable.

    Parameters
    ----------
    path : str or Path
        The output file.
    inputs : iterable of str, Path or None
        Every file (or folder) the run reads; None entries are skipped.
    option : str
        How the user names the output, for messages.

    Returns
    -------
    Path, the output path.

    Raises
    ------
    ScenarioError
        One line naming the option, the output and the problem (and the input it would
        replace).
    """
    try:
        return _check_output(Path(path), inputs, option)
    except OSError as exc:  # a name too long, a loop of symlinks...
        raise ScenarioError(f"{option} {path}: {exc.strerror or exc.__class__.__name__}") from None


def _check_output(path: Path, inputs, option: str) -> Path:
    if path.is_symlink():
        raise ScenarioError(f"{option} {path}: is a symbolic link; swarmplan replaces only regular files "
                            "(give the file it points to, or another name)")
    if path.exists():
        if path.is_dir():
            raise ScenarioError(f"{option} {path}: is a directory; give a file name")
        info = path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise ScenarioError(f"{option} {path}: is not a regular file (a device or FIFO?); "
                                f"swarmplan replaces only regular files")
        source = input_at(path, inputs)
        if source is not None:
            raise ScenarioError(f"{option} {path}: is an input of this run ({source}); choose another output")
        if not info.st_mode & 0o222 or not os.access(path, os.W_OK):
            raise ScenarioError(f"{option} {path}: is read-only; swarmplan does not replace it "
                                "(make it writable, or choose another output)")
    parent = path.parent
    if not parent.exists():
        raise ScenarioError(f"{option} {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise ScenarioError(f"{option} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ScenarioError(f"{option} {path}: cannot write in {parent}")
    return path


def input_at(path: str | Path, inputs) -> Path | None:
    """The input that the existing file ``path`` is, or lies in (None if none).

    Files are compared by identity (:func:`os.path.samefile`: device and inode), so a
    relative spelling, ``..``, a symbolic or hard link, or another letter case on a
    case-insensitive disk is still the same file; a folder input holds every file
    under it (a chart given as a folder).
    """
    path = Path(path)
    real = path.resolve()
    for source in inputs:
        if source is None:
            continue
        source = Path(source)
        try:
            if source.is_dir():
                if any(os.path.samefile(folder, source) for folder in real.parents):
                    return source
            elif source.exists() and os.path.samefile(path, source):
                return source
        except OSError:
            continue
    return None


def check_output_dir(path: str | Path, option: str = "-o") -> Path:
    """Refuse an output folder that cannot be made or written (missing folders are made)."""
    try:
        return _check_output_dir(Path(path), option)
    except OSError as exc:
        raise ScenarioError(f"{option} {path}: {exc.strerror or exc.__class__.__name__}") from None


def _check_output_dir(path: Path, option: str) -> Path:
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
    An ``OSError`` (read-only folder, disk full, ...) becomes one line of
    :class:`~swarmplan.errors.ScenarioError` naming ``path``; other errors pass through.
    ``suffix`` defaults to the target's, so writers that pick a format from the file
    name (matplotlib, Pillow) still do.
    """
    path = Path(path)
    tmp_path = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=suffix if suffix is not None else path.suffix,
                                   dir=path.parent)
        os.close(fd)
        tmp_path = Path(tmp)
        yield tmp_path
        with open(tmp_path, "rb+") as written:  # on the disk before it takes the name: a power cut
            os.fsync(written.fileno())           # leaves the old file or the new, never an empty one
        # mkstemp makes 0600: give the usual mode, or the mode of the file it replaces (a plan
        # kept private stays private); after the writing, which a read-only mode would stop.
        try:
            mode = stat.S_IMODE(os.stat(path).st_mode) if path.is_file() else 0o666 & ~_umask()
        except OSError:
            mode = 0o666 & ~_umask()
        os.chmod(tmp_path, mode)
        os.replace(tmp_path, path)
    except BaseException as exc:
        if tmp_path is not None:
            with contextlib.suppress(OSError):
                tmp_path.unlink(missing_ok=True)
        if isinstance(exc, OSError):
            raise ScenarioError(f"{path}: cannot write ({exc.strerror or exc.__class__.__name__})") from None
        raise


#: What a folder's record of the files one kind of output wrote there says it is.
WRITTEN_FORMAT = "swarmplan-written"


def written_record(kind: str) -> str:
    """The name of the record of the files the last ``kind`` output (``export``,
    ``report``) wrote into a folder: a hidden JSON file in that folder."""
    return f".swarmplan-{kind}.json"


@contextlib.contextmanager
def staged_folder(folder: str | Path, inputs=(), option: str = "-o", kind: str | None = None,
                  changes: dict | None = None) -> Iterator[Path]:
    """Yield an empty temporary folder (hidden inside ``folder`` when that exists, else
    beside it); on success its files move into ``folder`` all together, or none of them do.

    Before anything moves, every file to be replaced is checked as :func:`check_output`
    checks one (no folder, link, special or read-only file, no input of the run), so a
    refusal leaves ``folder`` as it was.  Then each old file is kept aside (a hard
    link) while the new one replaces it; if a move fails, the files already moved are
    put back.  A missing ``folder`` is the temporary folder renamed in one step.

    With ``kind``, the folder keeps a record of the files written (:func:`written_record`),
    and the files the last output of that kind wrote there that this one does not write
    are removed in the same all-or-nothing move: a vehicle left out of a new plan must
    not keep the old plan's mission beside the new ones.  Files the record does not
    name, and any that is no longer a plain file of ours (:func:`check_output`), stay.

    Parameters
    ----------
    folder : str or Path
        The output folder (made, with its parents, if missing).
    inputs : iterable of str, Path or None
        Every file or folder the run reads (see :func:`check_output`).
    option : str
        How the user names the folder, for messages.
    kind : str, optional
        What writes (``export``, ``report``): whose earlier files may be removed.
    changes : dict, optional
        Filled on success with ``removed`` (names of the earlier files removed) and
        ``others`` (names of the other visible files the folder holds, not written now).

    Raises
    ------
    ScenarioError
        One line: a file that must not be replaced, or a move that failed (then
        nothing was replaced).
    """
    check_output_dir(folder, option)
    named, folder = Path(folder), Path(os.path.abspath(folder))  # "." has a parent to stage beside
    made = [p for p in [folder.parent, *folder.parent.parents] if not p.exists()]
    staging = None
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        # Inside an existing folder, or the one a link names (its parent may not be
        # writable: -o /tmp, a mount's root), else beside it: one file system either way.
        inside = folder.is_dir()
        staging = Path(tempfile.mkdtemp(prefix=f".{folder.name}.", suffix=".tmp",
                                        dir=folder if inside else folder.parent))
        yield staging
        names = sorted(p.name for p in staging.iterdir())
        if kind is not None:
            _write_record(staging / written_record(kind), {n: _digest(staging / n) for n in names})
        removed = _move_in(staging, folder, named, inputs, option, kind)
        if changes is not None:
            changes["removed"] = removed
            changes["others"] = sorted(p.name for p in folder.iterdir()
                                       if p.name not in names and not p.name.startswith("."))
    except BaseException as exc:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)
        for p in made:  # the parents this call made, innermost first, if still empty
            with contextlib.suppress(OSError):
                p.rmdir()
        if isinstance(exc, OSError):
            raise ScenarioError(f"{option} {named}: cannot write ({exc.strerror or exc.__class__.__name__})") from None
        raise
    finally:
        if staging is not None:
            shutil.rmtree(staging, ignore_errors=True)


def _digest(path: Path) -> str | None:
    """SHA-256 of a plain file's bytes (None for anything else)."""
    if path.is_symlink() or not path.is_file():
        return None
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _write_record(path: Path, files: dict) -> None:
    """The record of the files an output wrote: their names, and each one's SHA-256 (a
    file changed since is no longer ours to remove)."""
    path.write_text(json.dumps({"format": WRITTEN_FORMAT, "files": sorted(files),
                                "sha256": {n: files[n] for n in sorted(files) if files[n]}}, indent=1) + "\n",
                    encoding="utf-8")


def _synced(folder: Path) -> None:
    """Every file in ``folder`` on the disk (a power cut after a move leaves it whole)."""
    for p in folder.iterdir():
        if p.is_file() and not p.is_symlink():
            with open(p, "rb") as f:
                os.fsync(f.fileno())


def _move_in(staging: Path, folder: Path, named: Path, inputs, option: str, kind: str | None) -> list[str]:
    """Move the files of ``staging`` into ``folder``, and remove the earlier files of
    ``kind`` it does not hold: all, or none (see :func:`staged_folder`).  Returns the
    names removed.

    A run killed half-way (no Python left to undo it) leaves a record that names every
    file either output may have left: the record first names both outputs' files, and
    names only the new ones once everything has moved."""
    _synced(staging)
    names = sorted(p.name for p in staging.iterdir())
    if not (folder.exists() or folder.is_symlink()):
        os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700; give the usual mode
        os.rename(staging, folder)
        return []
    for name in names:  # every refusal before the first move
        check_output(named / name, inputs, option)
    earlier = _earlier_files(folder, kind)
    stale = [name for name, digest in earlier.items() if name not in names and _ours(named / name, inputs)
             and (digest is None or _digest(folder / name) == digest)]  # changed since: the user's now
    record = written_record(kind) if kind is not None else None
    order = [n for n in names if n != record]
    if record is not None:  # both outputs' files named first, the new ones last
        both = Path(tempfile.mkdtemp(prefix=".record.", dir=staging)) / record
        # a name both write goes by name until it has moved (killed before: the old file)
        _write_record(both, {**earlier, **{n: None if n in earlier else _digest(staging / n) for n in order}})
        _synced(both.parent)
        order = [both, *order, *stale, record]
    else:
        order = [*order, *stale]
    kept = Path(tempfile.mkdtemp(prefix=".replaced.", dir=staging))
    moved: list[tuple[Path, Path | None]] = []
    removed: list[str] = []
    try:
        fresh: set = set()
        for k, item in enumerate(order):
            source = item if isinstance(item, Path) else staging / item
            name = source.name
            target, old = folder / name, None
            if name not in names:
                # On a case-insensitive disk an earlier S1.plan may be the new s1.plan.
                try:
                    info = target.stat()
                except FileNotFoundError:  # gone already
                    continue
                if (info.st_dev, info.st_ino) in fresh:
                    continue
            if target.exists():
                old = kept / f"{k}.{name}"  # the record is replaced twice
                try:
                    os.link(target, old)  # the old file stays in place until replaced
                except OSError:
                    shutil.copy2(target, old)
            moved.append((target, old))  # before the change: a Ctrl-C right after it is undone too
            if name in names:
                os.replace(source, target)
                info = target.stat()
                fresh.add((info.st_dev, info.st_ino))
            else:
                target.unlink()
                removed.append(name)
    except BaseException as exc:  # a disk error, or Ctrl-C half-way: put back what moved
        for target, old in reversed(moved):
            with contextlib.suppress(OSError):
                os.replace(old, target) if old is not None else target.unlink()
        if not isinstance(exc, OSError):
            raise
        raise ScenarioError(f"{option} {named / name}: cannot write ({exc.strerror or exc.__class__.__name__}); "
                            f"nothing in {named} was replaced") from None
    return removed


def _earlier_files(folder: Path, kind: str | None) -> dict[str, str | None]:
    """The files the record of ``kind`` in ``folder`` says the last such output wrote,
    with the SHA-256 each had (None where the record keeps none: a record written before
    records kept them, or a folder); none without a kind, a record, or a readable one."""
    if kind is None:
        return {}
    record = folder / written_record(kind)
    try:
        if record.is_symlink() or not record.is_file():
            return {}
        data = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    files = data.get("files") if isinstance(data, dict) and data.get("format") == WRITTEN_FORMAT else None
    if not isinstance(files, list):
        return {}
    digests = data.get("sha256") if isinstance(data.get("sha256"), dict) else {}
    # Plain names only: a record can never reach outside its folder.
    names = sorted({f for f in files if isinstance(f, str) and f not in ("", ".", "..") and Path(f).name == f
                    and f != written_record(kind)})
    return {n: digests[n] if isinstance(digests.get(n), str) else None for n in names}


def _ours(path: Path, inputs) -> bool:
    """Whether ``path`` is a plain file that may be removed (:func:`check_output` would
    let it be replaced); a missing one is skipped too."""
    if not path.is_file():
        return False
    try:
        check_output(path, inputs)
    except ScenarioError:
        return False
    return True


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
