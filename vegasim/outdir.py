"""Output folders: what vegasim may replace, how it writes them, and disk errors as one line.

Every folder vegasim creates for a user (a run directory, a stream written with ``encode
--out``, a comparison report, a scene export, an ablation table) holds a marker file,
:data:`MARKER`, naming its kind. An output folder is only ever replaced (or written into)
when it is

* absent or empty,
* marked with the same kind and holding nothing but that kind's own files, or
* unmarked but holding exactly the files an older vegasim wrote for that kind (see
  :data:`RUN` and the other kinds: e.g. a run directory with summary.json, frames.csv,
  objects.csv and nothing but run files),

so a user's own files are never deleted, ``--force`` included: ``--force`` may replace a
command's own kind of output, never a folder that holds anything else, nor a file. Anything
else is a one-line :class:`~vegasim.errors.UserError` naming the folder and the first file
that is not ours.

A replaced folder is built under a hidden temporary name beside its target
(``.NAME.tmp-PID-XXXXXXXX``) and swapped in by renames only when complete
(:class:`StagedDir`); files are written the same way (:func:`write_file`). Temporary names
left by a process that was killed (its PID no longer alive) are removed the next time the
same target is written (:func:`clean_stale`). A failed write (a full or read-only disk, a
path under a file) is a one-line error naming the output and what failed (:func:`writing`),
with the temporary folder removed and the previous output left as it was. A single-file
output (a fitted device profile) is recognised by its first line instead (:func:`check_file`).
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
from collections.abc import Iterator, Mapping
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from .cache import temp_path, write_atomic
from .errors import UserError

MARKER = ".vegasim-output"
"""The marker file in every output folder: one JSON object, ``{"vegasim_output": KIND}``."""

_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<what>tmp|partial|old)-(?P<pid>\d+)(?:-[0-9a-f]{8})?$")
"""Our temporary names: ``.NAME.tmp-PID[-HEX]`` (being written), ``.NAME.old-PID[-HEX]`` (a
previous output being swapped out) and ``.NAME.partial-PID`` (older scene exports)."""

# Errors about the disk being written, whatever file they name (and a write() on an open file
# raises ENOSPC with no file name at all).
_DISK_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG}


@dataclass(frozen=True)
class Kind:
    """One kind of output folder: the names it writes, and how to recognise an unmarked one.

    :param files: top-level file names this kind writes (a regular expression, whole name).
    :param folders: subfolder name -> the names allowed inside it (``None``: any folders,
        no files, e.g. a comparison's ``runs/``, whose runs are checked when replaced).
    :param needs: an unmarked folder (from a vegasim before markers) is this kind only if it
        holds one of these alternatives (``a+b``: both ``a`` and ``b``).
    """

    name: str
    label: str
    files: str
    folders: Mapping[str, str | None] = field(default_factory=dict)
    needs: tuple[str, ...] = ()

    def recognised(self, names: set[str]) -> bool:
        """Whether an unmarked folder holding ``names`` (all of them this kind's) is one."""
        return any(all(n in names for n in alt.split("+")) for alt in self.needs)

    def foreign(self, folder: Path) -> str | None:
        """The first entry of ``folder`` this kind does not write (None: all are ours)."""
        for entry in sorted(folder.iterdir(), key=lambda p: p.name):
            name = entry.name
            if name == MARKER and entry.is_file():
                continue
            if name in self.folders and entry.is_dir() and not entry.is_symlink():
                inner = self.folders[name]
                for sub in sorted(entry.iterdir(), key=lambda p: p.name):
                    if sub.name == MARKER and sub.is_file():
                        continue
                    if inner is None:
                        if not sub.is_dir() or sub.is_symlink():
                            return f"{name}/{sub.name}"
                    elif not (sub.is_file() and re.fullmatch(inner, sub.name)):
                        return f"{name}/{sub.name}"
                continue
            if _TEMP.match(name):
                continue  # our own temporary names (of this folder's files), cleaned when stale
            if not (entry.is_file() and not entry.is_symlink() and re.fullmatch(self.files, name)):
                return name
        return None


RUN = Kind(
    "run",
    "run directory",
    files=r"summary\.json|frames\.csv|objects\.csv|displays\.csv|trace\.json|scenario\.json"
    r"|run-key\.txt",
    folders={"frames": r"\d+-(render|truth|fresh)\.png"},
    needs=("summary.json+frames.csv+objects.csv",),
)
# A stream as the encoder writes it (docs/stream-format.md): the manifest, its digest, the
# encoder's timings and one chunk per GOV.
STREAM = Kind(
    "stream",
    "stream",
    files=r"manifest\.json|manifest\.sha256|timings\.json|gov_\d+\.safetensors",
    needs=("manifest.json",),
)
# A comparison or a sweep (vegasim sweep, docs/sweep.md): its runs, its table and its report.
REPORT = Kind(
    "report",
    "comparison report",
    files=r"report\.html|report\.md|object_choices\.csv|results\.parquet|results\.csv|sweep\.json",
    folders={"figures": r"[\w.+-]+\.png", "runs": None, "failed": r"[\w.+=-]+\.txt"},
    needs=("runs",),
)
SCENE = Kind(
    "scene",
    "scene export",
    files=r"frame_\d+\.ply|cameras\.json|labels\.json",
    needs=("cameras.json+labels.json",),
)
ABLATION = Kind(
    "ablation",
    "ablation table",
    files=r"ablation\.md|ablation\.json",
    folders={c: STREAM.files for c in ("vega", "base", "big", "tiny", "3dgs")},
    needs=("ablation.json",),
)
# vegasim paper (vegasim.paper): its page, one CSV per table, the figures and its sweeps.
PAPER = Kind(
    "paper",
    "paper reproduction",
    files=r"paper\.md|paper\.json|(table\d|fig\d+)\.csv",
    folders={"figures": r"[\w.+-]+\.png", "sweeps": None},
    needs=("paper.md",),
)
KINDS: dict[str, Kind] = {k.name: k for k in (RUN, STREAM, REPORT, SCENE, ABLATION, PAPER)}

State = Literal["absent", "empty", "ours"]


@dataclass(frozen=True)
class FileKind:
    """A single-file output (a fitted device profile): recognised by its first line."""

    name: str
    label: str
    header: str  # a regular expression the file's first line starts with


CALIBRATION = FileKind(
    "calibration",
    "device profile written by vegasim calibrate",
    header=r"# Device profile .*, written by `vegasim calibrate",
)


def _refusal(kind: Kind, detail: str) -> str:
    return f"{detail}; not replacing it (vegasim only replaces an empty folder or its own {kind.label})"


def check(path: str | Path, kind: Kind) -> State:
    """Whether ``path`` may be (re)written as ``kind``: ``absent``, ``empty`` or ``ours``;
    anything else is a one-line :class:`UserError` naming the path and the first foreign
    entry. Streams and ablation rungs inside a folder are checked when they are replaced."""
    p = Path(path)
    where = str(p)
    if p.is_symlink():
        raise UserError(_refusal(kind, "is a symbolic link"), where=where)
    if not p.exists():
        return "absent"
    if not p.is_dir():
        raise UserError(_refusal(kind, "exists and is a file, not a folder"), where=where)
    try:
        names = {e.name for e in p.iterdir()}
        if not names:
            return "empty"
        marked = _marker_kind(p, kind) if MARKER in names else None
        if marked is not None and marked != kind.name:
            other = KINDS[marked].label if marked in KINDS else marked
            raise UserError(
                _refusal(kind, f"holds a vegasim {other}, not a {kind.label}"), where=where
            )
        bad = kind.foreign(p)
        if bad is None and marked is None and not kind.recognised(names):
            need = " or ".join(a.replace("+", " and ") for a in kind.needs)
            raise UserError(
                _refusal(kind, f"is not a vegasim {kind.label} (no {need})"), where=where
            )
    except OSError as e:
        raise UserError(f"cannot read the folder ({describe(e)})", where=where) from None
    if bad is not None:
        raise UserError(
            _refusal(kind, f"holds {bad}, which is not part of a vegasim {kind.label}"), where=where
        )
    return "ours"


def check_file(path: str | Path, kind: FileKind) -> State:
    """Whether the file ``path`` may be (re)written as ``kind``: ``absent``, or ``ours`` when
    its first line is ``kind``'s header; a folder or any other file is a one-line error."""
    p = Path(path)
    if p.is_symlink() and not p.exists():
        raise UserError(
            f"is a dangling symbolic link; not replacing it (vegasim only replaces a {kind.label})",
            where=str(p),
        )
    if not p.exists():
        return "absent"
    if p.is_dir():
        raise UserError("is a folder, not a file; not replacing it", where=str(p))
    try:
        with open(p, "rb") as f:
            first = f.readline(4096).decode("utf-8", "replace")
    except OSError as e:
        raise UserError(f"cannot read the file ({describe(e)})", where=str(p)) from None
    if not re.match(kind.header, first):
        raise UserError(
            f"exists and is not a {kind.label}; not replacing it (remove it, or choose another path)",
            where=str(p),
        )
    return "ours"


def _marker_kind(folder: Path, kind: Kind) -> str:
    """The kind a marker names; a marker vegasim could not have written is foreign."""
    m = folder / MARKER
    try:
        data = json.loads(m.read_text(encoding="utf-8"))
        kind = data["vegasim_output"]
        if not isinstance(kind, str):
            raise TypeError(kind)
        return kind
    except (OSError, ValueError, TypeError, KeyError):
        raise UserError(
            _refusal(kind, f"holds a {MARKER} that vegasim did not write"), where=str(folder)
        ) from None


def marker_text(kind: Kind) -> str:
    return json.dumps({"vegasim_output": kind.name}) + "\n"


def write_marker(folder: Path, kind: Kind) -> None:
    (folder / MARKER).write_text(marker_text(kind), encoding="utf-8")


# -- temporary names ------------------------------------------------------------------------
def pid_alive(pid: int) -> bool:
    """Whether a process with this id exists (one we may not signal counts as alive)."""
    if pid <= 0:
        return True  # not a real process id: never treat its folder as stale
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale(final: str | Path) -> list[Path]:
    """Remove the temporary names beside ``final`` that killed processes left (their PID is
    not alive); only names of :data:`_TEMP`'s pattern for this very target are touched. A
    previous output caught mid-swap (``.NAME.old-PID``, with ``NAME`` itself missing) is
    renamed back into place rather than deleted. Returns what was removed."""
    final = Path(final)
    removed: list[Path] = []
    try:
        entries = list(final.parent.iterdir())
    except OSError:
        return removed  # no parent yet (or unreadable): nothing of ours there
    for p in sorted(entries, key=lambda e: e.name):
        m = _TEMP.match(p.name)
        if m is None or m.group("name") != final.name:
            continue
        pid = int(m.group("pid"))
        if pid == os.getpid() or pid_alive(pid):
            continue
        if m.group("what") == "old" and not final.exists() and not final.is_symlink():
            try:
                os.replace(p, final)
                continue
            except OSError:
                pass
        _remove(p)
        removed.append(p)
    return removed


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        try:
            p.unlink()
        except OSError:
            pass


# -- errors ---------------------------------------------------------------------------------
def describe(e: OSError, shown: str | None = None) -> str:
    """An OSError in a few words: its reason, and the file it names (``shown`` instead, when
    given: the output a temporary name stands for)."""
    reason = e.strerror or str(e) or e.__class__.__name__
    short = re.fullmatch(r"(\d+) requested and (\d+) written", str(e))
    if e.errno is None and short:  # numpy's tofile on a full disk gives no errno
        reason = f"short write, {short.group(2)} of {short.group(1)} bytes: is the disk full?"
    if e.errno == errno.EEXIST and e.filename is not None and Path(os.fspath(e.filename)).is_file():
        reason = "a file is in the way of a folder"  # mkdir under a path that is a file
    if shown is not None:
        return f"{reason}: {shown}" if shown else reason
    if e.filename is None:
        return reason
    text = f"{reason}: {os.fspath(e.filename)}"
    if e.filename2 is not None:
        text += f" -> {os.fspath(e.filename2)}"
    return text


def oserror_line(e: OSError) -> str:
    """An OSError as the CLI's one line: the file first, then the reason."""
    reason = e.strerror or str(e) or e.__class__.__name__
    if e.filename is None:
        return reason
    where = os.fspath(e.filename) + (
        f" -> {os.fspath(e.filename2)}" if e.filename2 is not None else ""
    )
    return f"{where}: {reason}"


def _shown(name: object, roots: tuple[Path, ...], final: Path) -> str | None:
    """How an OSError's file ``name`` reads in a message about ``final``: its path inside
    ``final`` or one of the temporary ``roots`` standing for it (``""`` for the root itself),
    the name as it is when it is a folder above ``final`` (creating the parents failed), or
    None when it is some other file."""
    try:
        f = Path(os.fspath(name)).absolute()  # type: ignore[call-overload]
    except (TypeError, ValueError):
        return None
    for root in (*roots, final):
        a = root.absolute()
        if f == a:
            return ""
        if a in f.parents:
            return f.relative_to(a).as_posix()
    if f in final.absolute().parents:
        return os.fspath(name)  # type: ignore[call-overload]
    return None


@contextmanager
def writing(final: str | Path, what: str, *temps: Path) -> Iterator[None]:
    """Turn an OSError about writing ``final`` (or ``temps``: the temporary names that stand
    for it, or the folders above it) into one line, ``FINAL: cannot write the WHAT (No space
    left on device: FILE)``, FILE being the file inside it; a full or read-only disk under
    another file becomes ``FILE: cannot write (...)``. OSErrors about other files (an input
    that cannot be read) pass through unchanged."""
    final = Path(final)
    try:
        yield
    except OSError as e:
        names = [n for n in (e.filename, e.filename2) if n is not None]
        shown = next((r for n in names if (r := _shown(n, temps, final)) is not None), None)
        if not names or shown is not None:
            raise UserError(
                f"cannot write the {what} ({describe(e, shown or '')})", where=str(final)
            ) from None
        if e.errno in _DISK_ERRNOS:
            raise UserError(f"cannot write ({e.strerror})", where=os.fspath(names[0])) from None
        raise


# -- writing --------------------------------------------------------------------------------
class StagedDir:
    """An output folder of ``kind`` built under a temporary name, renamed into place when
    complete (:meth:`commit`); :meth:`abort` removes the temporary folder. The target is
    checked (:func:`check`) on construction and again just before the swap, and stale
    temporary names beside it are cleaned first."""

    def __init__(self, final: str | Path, kind: Kind) -> None:
        self.final = Path(final)
        self.kind = kind
        self.state = check(self.final, kind)
        self.tmp = temp_path(self.final)
        with writing(self.final, kind.label, self.tmp):
            self.final.parent.mkdir(parents=True, exist_ok=True)
            clean_stale(self.final)
            self.tmp.mkdir()
        self._done = False

    def path(self, name: str) -> Path:
        return self.tmp / name

    def writing(self) -> AbstractContextManager[None]:
        """:func:`writing` for this folder (its temporary name included)."""
        return writing(self.final, self.kind.label, self.tmp)

    def commit(self) -> Path:
        """Mark the folder and swap it into place; the previous output, if any, is removed
        only after the new one is in place (and put back if the last rename fails)."""
        with self.writing():
            write_marker(self.tmp, self.kind)
            check(self.final, self.kind)  # nothing foreign appeared there while we worked
            old = None
            if self.final.exists():
                old = temp_path(self.final, "old")
                os.replace(self.final, old)
            try:
                os.replace(self.tmp, self.final)
            except BaseException:
                if old is not None:
                    os.replace(old, self.final)
                raise
        self._done = True
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.final

    def abort(self) -> None:
        """Remove the temporary folder; the existing output is untouched."""
        if not self._done:
            shutil.rmtree(self.tmp, ignore_errors=True)

    def __enter__(self) -> StagedDir:
        return self

    def __exit__(self, *exc: object) -> None:
        self.abort()


def prepare(folder: str | Path, kind: Kind) -> Path:
    """An output folder written in place (a comparison: its runs are reused between calls):
    checked, created if absent, and marked. Its files are each written with :func:`write_file`."""
    folder = Path(folder)
    check(folder, kind)
    with writing(folder, kind.label):
        folder.mkdir(parents=True, exist_ok=True)
        if not (folder / MARKER).is_file():
            write_marker(folder, kind)
    return folder


def write_file(path: str | Path, data: str | bytes, *, what: str | None = None) -> Path:
    """Write one file atomically: a temporary sibling, then a rename over ``path``; a failure
    leaves the previous file as it was and no temporary behind (one-line :class:`UserError`)."""
    path = Path(path)
    if path.is_dir():
        raise UserError("is a folder, not a file; not replacing it", where=str(path))
    tmp = temp_path(path)
    payload = data.encode("utf-8") if isinstance(data, str) else data
    with writing(path, what or "file", tmp):
        clean_stale(path)
        write_atomic(path, lambda f: f.write(payload), tmp=tmp)
    return path


def replace_dir(src: Path, dst: Path) -> None:
    """Swap a finished folder ``src`` into ``dst`` (a subfolder of an output written in
    place, e.g. a report's figures/): the old one is removed after the rename."""
    old = None
    if dst.exists():
        old = temp_path(dst, "old")
        os.replace(dst, old)
    try:
        os.replace(src, dst)
    except BaseException:
        if old is not None:
            os.replace(old, dst)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
