"""Writing a run's outputs safely: checked up front, atomic per file, consistent as a set.

Rules (the README's "Outputs" section says the same to users):

- An output file is written only as a regular file. An existing path that is anything else
  (a device node, a FIFO, a socket, a directory) is refused before any work starts.
- A symlink that stood at an output path when the run began is followed: the file it points
  to is replaced (it must be a regular file or not exist yet); the link itself is left as it
  is. Anything that took an output's place during the run (a link, a FIFO, a file planted by a
  plugged-in planner) is replaced itself, never followed; a directory there stops the commit.
- No input of the run (map, path file, ...) is ever removed or replaced.
- New files get the usual ``0666 & ~umask`` mode; a replaced file keeps its mode.
- A run's files are first written into a hidden staging directory and then moved into place
  together, with SIGINT/SIGTERM held back for those few renames, so an interrupted run leaves
  either the previous run's whole set or the new one's, never a mixture.
"""
from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import shutil
import signal
import stat
import tempfile
import threading
from pathlib import Path

from sim.rows import Rows

_STAGING_PREFIX = ".boxplan-staging-"
_COMMIT_LOCK = threading.Lock()   # held while a staged set is moved into place


class OutputError(ValueError):
    """An output path that cannot, or must not, be written (checked before the work)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISREG, "regular file"), (stat.S_ISDIR, "directory"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device"), (stat.S_ISFIFO, "FIFO"), (stat.S_ISSOCK, "socket")):
        if test(mode):
            return name
    return "special file"


def _nearest_existing(path: Path) -> Path:
    p = path
    while not os.path.lexists(p) and p != p.parent:
        p = p.parent
    return p


def _probe_writable(directory: Path, shown: str) -> None:
    """Create and remove a file in ``directory``: the only check that also sees read-only mounts."""
    try:
        fd, probe = tempfile.mkstemp(dir=directory, prefix=".boxplan-probe-")
    except OSError as exc:
        raise OutputError(f"{shown}: cannot write in {directory}: {exc.strerror or exc}") from None
    os.close(fd)
    os.unlink(probe)


def _check_length(p: Path, shown: str) -> None:
    """Refuse a path longer than the system's PATH_MAX or with a component over NAME_MAX."""
    base = _nearest_existing(p)
    base = base if base.is_dir() else base.parent
    try:
        name_max, path_max = os.pathconf(base, "PC_NAME_MAX"), os.pathconf(base, "PC_PATH_MAX")
    except (OSError, ValueError):
        name_max, path_max = 255, 4096
    if len(os.fsencode(str(p))) >= path_max:
        raise OutputError(f"{shown[:80]}...: the path is longer than the system's {path_max} bytes")
    for part in p.parts:
        if len(os.fsencode(part)) > name_max:
            raise OutputError(f"{shown[:80]}...: a name in it is longer than the system's {name_max} bytes")


def _resolved(path, what: str) -> tuple[str, Path]:
    """(the path as given, its real path), refusing an empty path or one too long (one line)."""
    shown = str(path)
    if not shown:
        raise OutputError(f"the {what} must not be an empty path")
    p = Path(os.path.realpath(path))
    _check_length(p, shown)
    return shown, p


def check_dir(path: str | os.PathLike, what: str = "output directory") -> Path:
    """An output directory: an existing writable directory, or one that can be created there.

    Raises OutputError (one line) otherwise; creates nothing.
    """
    shown, p = _resolved(path, what)
    if os.path.exists(p):
        if not p.is_dir():
            raise OutputError(f"{shown}: exists and is not a directory (a {_kind(os.stat(p).st_mode)}); "
                              f"the {what} must be a directory")
        _probe_writable(p, shown)
        return p
    base = _nearest_existing(p)
    if not base.is_dir():
        raise OutputError(f"{shown}: cannot create the {what}: {base} is not a directory")
    _probe_writable(base, shown)
    return p


def check_file(path: str | os.PathLike, what: str = "output file", make_parents: bool = True) -> Path:
    """An output file: absent or a regular file (symlinks followed), in a writable directory
    (one that exists, or with ``make_parents``, one that can be created).

    Returns the real path that will be replaced. Raises OutputError (one line); creates nothing.
    """
    shown, p = _resolved(path, what)
    if os.path.exists(p):
        mode = os.stat(p).st_mode
        if not stat.S_ISREG(mode):
            raise OutputError(f"{shown}: exists and is not a regular file (a {_kind(mode)}); "
                              f"refusing to replace it with the {what}")
    if not make_parents and not p.parent.is_dir():
        raise OutputError(f"{shown}: no such directory {p.parent} (the {what} goes into a directory that exists)")
    check_dir(p.parent, f"directory of the {what}")
    return p


def check_distinct(outputs: dict, inputs: dict) -> None:
    """Refuse (OutputError, one line) an output file that is one of the run's existing input
    files or another of its outputs: each dict maps a description to a path (symlinks followed)."""
    seen: dict[str, str] = {}
    for what, path in inputs.items():
        if path is not None and os.path.isfile(path):
            seen.setdefault(os.path.realpath(path), f"the {what}")
    for what, path in outputs.items():
        real = os.path.realpath(path)
        if real in seen:
            raise OutputError(f"{path}: the {what} would replace {seen[real]}; choose another path")
        seen[real] = f"the {what}"


COMPACT_LIST = 256   # a list longer than this is written one item per line, each item compact


def report_json(value) -> str:
    """``value`` as standard JSON (no infinities: those become null), indented as
    ``json.dumps(indent=2)`` would, except that a list of more than COMPACT_LIST items (a long
    path's points and segments) has one compact item per line, written by the C encoder: a
    100,000-point report in a second, not ten. ``sim.rows`` views count as the lists they stand for."""
    out = io.StringIO()
    write_report_json(value, out)
    return out.getvalue()


def write_report_json(value, fh) -> None:
    """``report_json(value)`` written to the text file ``fh`` piece by piece (a long list one
    item at a time), so the text of a long report is never whole in memory. ``fh`` must be
    seekable: a non-finite float met on the way starts the file again from the null-ed value."""
    start = fh.tell()
    try:
        _write(value, 0, fh)
    except ValueError:   # a non-finite float somewhere: the slow walk that nulls them
        fh.seek(start)
        fh.truncate()
        _write(json_safe(value), 0, fh)


def _write(v, level: int, fh) -> None:
    pad = "  " * level
    if isinstance(v, dict) and v and all(isinstance(k, str) for k in v):
        fh.write("{\n")
        for n, (k, x) in enumerate(v.items()):
            fh.write((",\n" if n else "") + f"{pad}  {json.dumps(str(k))}: ")
            _write(x, level + 1, fh)
        fh.write("\n" + pad + "}")
    elif isinstance(v, (list, tuple, Rows)) and len(v) > COMPACT_LIST:
        encode = json.JSONEncoder(allow_nan=False, separators=(", ", ": ")).encode
        items = v.json_items() if isinstance(v, Rows) else (encode(x) for x in v)
        fh.write("[\n")
        for n, text in enumerate(items):
            fh.write((",\n" if n else "") + pad + "  " + text)
        fh.write("\n" + pad + "]")
    else:
        fh.write(json.dumps(list(v) if isinstance(v, Rows) else v, indent=2, allow_nan=False).replace("\n", "\n" + pad))


def json_safe(value):
    """``value`` with every non-finite float (a clearance with no box at all: infinity) as None,
    so that ``json.dumps(..., allow_nan=False)`` writes standard JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, Rows)):
        return [json_safe(v) for v in value]
    return value


def _umask() -> int:
    with _UMASK_LOCK:
        mask = os.umask(0o022)
        os.umask(mask)
    return mask


_UMASK_LOCK = threading.Lock()


def _mode_for(target: Path) -> int:
    """A replaced regular file's mode; a new file's (or one replacing anything else) from the umask."""
    try:
        st = os.lstat(target)
        if stat.S_ISREG(st.st_mode):
            return stat.S_IMODE(st.st_mode)
    except OSError:
        pass
    return 0o666 & ~_umask()


def _temp_beside(path: str | os.PathLike) -> tuple[Path, Path]:
    """(real target, a new empty temporary file in the target's directory) for ``path``."""
    target = check_file(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # a short prefix: ".NAME.XXXXXXXX.tmp" of a 250-byte NAME would exceed NAME_MAX
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:64]}.", suffix=".tmp")
    os.close(fd)
    return target, Path(tmp)


@contextlib.contextmanager
def atomic_output(path: str | os.PathLike):
    """Yield a temporary path beside ``path``; renamed onto it only when the block succeeds.

    Whatever writes the file (json, Pillow, matplotlib), ``path`` is never left half-written,
    and a symlink at ``path`` is written through (its target is replaced).
    """
    target, tmp = _temp_beside(path)
    try:
        yield tmp
        os.chmod(tmp, _mode_for(target))
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename: never half-written."""
    with atomic_output(path) as tmp:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())


@contextlib.contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM back (delivered when the block ends); a no-op off the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _remove_stale_staging(out: Path) -> None:
    """Remove staging directories left by runs that died without cleaning up (SIGKILL, power
    loss): those whose process (its id is in the name) no longer exists."""
    for d in out.glob(f"{_STAGING_PREFIX}*"):
        pid = d.name[len(_STAGING_PREFIX):].split("-", 1)[0]
        if pid.isdigit():   # (a name without a process id is of the old naming: stale too)
            try:
                os.kill(int(pid), 0)
                continue          # its run is still going
            except PermissionError:
                continue          # another user's live process
            except ProcessLookupError:
                pass
        if d.is_dir():
            shutil.rmtree(d, ignore_errors=True)


class CommitError(OSError):
    """An output that cannot be put in place: something took its place during the run."""


def _entry(path: Path) -> tuple:
    """What is at ``path`` now, without following a link: ("absent",), ("file", inode),
    ("dir", inode), ("link", its text, where it leads) or ("other", kind)."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return ("absent",)
    except OSError:
        return ("other", "unreadable")
    if stat.S_ISLNK(st.st_mode):
        try:
            return ("link", os.readlink(path), os.path.realpath(path))
        except OSError:
            return ("other", "link")
    if stat.S_ISREG(st.st_mode):
        return ("file", st.st_dev, st.st_ino)
    if stat.S_ISDIR(st.st_mode):
        return ("dir", st.st_dev, st.st_ino)
    return ("other", _kind(st.st_mode))


class Staging:
    """A run's output set, written into a hidden directory and committed together.

    ``names`` and ``dirs``: every file and directory a run may write into ``out_dir``
    (``sim.artifacts``): a new run's set replaces the old one's whole, so one of those this run
    does not write is removed (never any other file, and never one of the run's inputs). Made
    before the run's work starts, it notes what stands at each output path then (``inputs``:
    the run's input files; ``externals``: output files outside ``out_dir``, e.g. ``--report
    FILE``). ``path(name)`` gives where to write ``out_dir/name`` for now; ``external(final)``
    the same for a file outside ``out_dir``. ``commit()`` moves everything into place (files of
    a subdirectory such as ``frames/`` replace that subdirectory's old ``*.png`` files) with
    signals held; ``discard()`` (also on leaving the ``with`` block without a commit) removes
    what was staged.

    A link that stood at an output path when the run began is written through, as the user
    set it up; anything that took an output's place during the run (a planted link, FIFO or
    file) is replaced itself, never followed, and a directory there is a ``CommitError``.
    """

    _live: set["Staging"] = set()   # for a hard exit on a signal: see discard_all()

    def __init__(self, out_dir: Path, names=(), dirs=(), inputs=(), externals=()):
        self.out = Path(out_dir)
        self.out_real = os.path.realpath(self.out)
        self.names, self.run_dirs = tuple(names), tuple(dirs)
        self.before = {name: _entry(self.out / name) for name in self.names + self.run_dirs}
        self.before.update({os.path.abspath(p): _entry(Path(p)) for p in externals if p is not None})
        self.inputs = {os.path.realpath(p) for p in inputs if p is not None and os.path.isfile(p)}
        self.dir: Path | None = None
        self.externals: list[tuple[Path, Path]] = []
        self.dirs: list[str] = []
        Staging._live.add(self)

    def _ensure(self) -> Path:
        if self.dir is None:
            self.out.mkdir(parents=True, exist_ok=True)
            self._same_directory()
            _remove_stale_staging(self.out)
            self.dir = Path(tempfile.mkdtemp(dir=self.out_real, prefix=f"{_STAGING_PREFIX}{os.getpid()}-"))
        return self.dir

    def _same_directory(self) -> None:
        if os.path.realpath(self.out) != self.out_real:
            raise CommitError(errno.EXDEV, "the output directory was replaced by a link to elsewhere during the run",
                              str(self.out))

    def path(self, name: str) -> Path:
        p = self._ensure() / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def subdir(self, name: str) -> Path:
        """A staged subdirectory whose ``*.png`` files replace those of ``out_dir/name``."""
        self.dirs.append(name)
        return self.path(name + "/.keep").parent

    def external(self, final: Path) -> Path:
        target = self._destination(Path(final), os.path.abspath(final))
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name[:64]}.", suffix=".tmp")
        os.close(fd)
        self.externals.append((Path(tmp), target))
        return Path(tmp)

    def _destination(self, p: Path, key: str) -> Path:
        """Where the output for path ``p`` goes: through a link that was there when the run
        began, else ``p`` itself (whatever was planted there is replaced, not followed)."""
        before, now = self.before.get(key, ("absent",)), _entry(p)
        if before[0] == "link" and now == before:
            target = Path(before[2])
            if _entry(target)[0] not in ("absent", "file"):
                raise CommitError(errno.EEXIST, "the link there now leads to something that is not a file", str(p))
            return target
        if now[0] == "dir":
            raise CommitError(errno.EISDIR, "a directory took the place of this output during the run", str(p))
        return p

    def _frames_dir(self, name: str) -> Path:
        """``out_dir/name``, made if absent: a directory, or the user's own link to one."""
        p = self.out / name
        before, now = self.before.get(name, ("absent",)), _entry(p)
        if now[0] == "absent":
            p.mkdir()
            return p
        if now[0] == "dir" or (now[0] == "link" and now == before and os.path.isdir(p)):
            return p
        raise CommitError(errno.ENOTDIR, "something other than its directory took its place during the run", str(p))

    def commit(self, last: Path | None = None) -> None:
        """Move the staged set into place; ``last`` (a final path, e.g. the report) moves last.

        Signals are held on the main thread; a hard exit from another thread (run_sim's)
        waits for the commit through ``discard_all``."""
        lasts = {os.path.abspath(last), os.path.realpath(last)} if last is not None else set()
        with _COMMIT_LOCK, signals_held():
            self._same_directory()
            moves: list[tuple[Path, Path]] = []
            if self.dir is not None:   # every destination is checked before anything is created or moved
                for staged in sorted(self.dir.iterdir()):
                    if staged.is_file() and staged.name not in self.dirs:
                        moves.append((staged, self._destination(self.out / staged.name, staged.name)))
                for name in self.dirs:
                    final_dir = self._frames_dir(name)
                    moves += [(new, final_dir / new.name) for new in sorted((self.dir / name).glob("*.png"))]
            moves += self.externals
            moves.sort(key=lambda m: os.path.abspath(m[1]) in lasts)
            for name in self.dirs:
                for old in (self.out / name).glob("*.png"):
                    if old.is_file() and not old.is_symlink() and os.path.realpath(old) not in self.inputs:
                        old.unlink()
            for staged, final in moves:
                os.chmod(staged, _mode_for(final))
                os.replace(staged, final)
            self._remove_stale({os.path.abspath(final) for _staged, final in moves})
            self.externals = []
            self.discard()

    def _remove_stale(self, written: set) -> None:
        """An earlier run's outputs this run did not write go (files, and links planted since
        the run began); inputs and what the user put there (their own links) stay."""
        for name in self.names:
            old = self.out / name
            now = _entry(old)
            if os.path.abspath(old) in written or now[0] not in ("file", "link"):
                continue
            if now[0] == "link" and now == self.before[name]:
                continue
            if os.path.realpath(old) in self.inputs and now[0] == "file":
                continue
            old.unlink()
        for name in self.run_dirs:
            d = self.out / name
            if name not in self.dirs and _entry(d)[0] == "dir":
                for png in d.glob("*.png"):
                    if png.is_file() and not png.is_symlink() and os.path.realpath(png) not in self.inputs:
                        png.unlink()
                with contextlib.suppress(OSError):   # an empty frames/ says nothing; one with the user's files stays
                    d.rmdir()

    def discard(self) -> None:
        for tmp, _final in self.externals:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
        self.externals = []
        if self.dir is not None:
            shutil.rmtree(self.dir, ignore_errors=True)
            self.dir = None
        Staging._live.discard(self)

    @classmethod
    def discard_all(cls) -> None:
        """Remove everything every live staging holds (before a hard exit on a signal), after
        any commit in progress has finished: the old set or the new one, never a mixture."""
        with _COMMIT_LOCK:
            for s in list(cls._live):
                s.discard()

    def __enter__(self) -> "Staging":
        return self

    def __exit__(self, *exc) -> None:
        self.discard()
