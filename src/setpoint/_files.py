"""Output files: checked before the work, written atomically, never overwriting a
user's file without ``force``."""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path

from .errors import OutputExistsError, OutputPathError


def check_writable(path: str | Path, force: bool) -> Path:
    p = Path(path)
    if os.path.lexists(p) and not force:       # a dangling symlink is the user's too
        raise OutputExistsError("already exists", file=str(p),
                                hint="pass --force to overwrite it, or choose another name")
    return p


def check_output(path: str | Path, force: bool, *, directory: bool = False) -> Path:
    """Before any work: ``path`` can be written (a file; with ``directory``, a directory
    to create or fill).  It is not there, or ``force``; it is not the wrong kind; its
    parent directory exists and is writable."""
    p = Path(path)
    if directory:
        if p.exists() and not p.is_dir():
            raise OutputPathError("this is a file, and a directory is needed here", file=str(p),
                                  hint="give a new or an existing directory")
    else:
        if p.is_dir():
            raise OutputPathError("this is a directory, and a file name is needed here",
                                  file=str(p), hint=f"name a file inside it: {p}{os.sep}NAME")
        check_writable(p, force)
    parent = p.parent
    if p.is_dir():                    # an existing directory to fill: it must be writable
        parent = p
    if not parent.is_dir():
        raise OutputPathError(f"the directory {parent} does not exist"
                              if not parent.exists() else f"{parent} is not a directory",
                              file=str(p), hint=f"create it first (mkdir -p {parent}), or "
                                                "choose another place")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"cannot write into {parent}: permission denied", file=str(p),
                              hint="choose a directory you can write to")
    return p


def check_outputs(paths, force: bool) -> list[Path]:
    """check_output for every file a command will write, all before the work."""
    return [check_output(p, force) for p in paths]


@contextlib.contextmanager
def interrupts_deferred():
    """Hold Ctrl-C (SIGINT) until the block is done, then raise KeyboardInterrupt: a
    document half written to stdout (``--json > out.json``) is invalid JSON."""
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def write_stdout(text: str) -> None:
    """A whole document to stdout, not cut by Ctrl-C."""
    with interrupts_deferred():
        sys.stdout.write(text)
        sys.stdout.flush()


def write_atomic(path: str | Path, data: str | bytes, *, force: bool = False) -> Path:
    """Write to a temporary file beside ``path``, flush it to disk, then rename it over
    ``path``: a reader (or a crash, a kill, Ctrl-C) sees the old file or the whole new
    one, never a part.  Ctrl-C waits until the (short) write is done."""
    with interrupts_deferred():
        with open_atomic(path, "wb" if isinstance(data, bytes) else "w", force=force) as fh:
            fh.write(data)
    return Path(path)


@contextlib.contextmanager
def open_atomic(path: str | Path, mode: str = "w", *, force: bool = False):
    """A file to write bit by bit (a sweep's 10⁶ runs as they finish): a temporary
    file beside ``path``, flushed to disk and renamed over it when the block ends,
    removed if it raises (Ctrl-C included), so ``path`` is never half written."""
    p = check_writable(path, force)
    p.parent.mkdir(parents=True, exist_ok=True)
    # mkstemp makes the file 0600; a report is an ordinary file (umask applies).
    umask = os.umask(0)
    os.umask(umask)
    with replaced_atomically(p, mode, 0o666 & ~umask) as fh:
        yield fh


@contextlib.contextmanager
def replaced_atomically(p: Path, mode: str, file_mode: int):
    """The one atomic write: a temporary file in ``p``'s folder, flushed, given
    ``file_mode`` and renamed over ``p``; on any exception it is removed and ``p``
    is untouched.  Callers decide whether ``p`` may be replaced (``open_atomic``
    checks --force; the simulation cache replaces its own files)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8",
                                                             "newline": ""})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, file_mode)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    fsync_directory(p.parent)


def fsync_directory(path: str | Path) -> None:
    """Make a rename in ``path`` durable (POSIX: the directory entry is data too)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:                  # some file systems refuse fsync on a directory
        pass
    finally:
        os.close(fd)


# ------------------------------------------------- a directory written as a whole
# A report directory is built in a hidden temporary directory beside it and swapped
# into place at the end, so a killed run leaves the previous report whole (and at
# worst its temporary directory, which the next run removes).  The manifest lists
# every file setpoint wrote there with its hash: a directory that holds nothing else,
# unchanged, is setpoint's own and is replaced without --force; anything else a user
# put or edited there blocks until they say --force.
MANIFEST = ".setpoint-report.json"
_TEMP = ".setpoint-tmp-"
_STALE_S = 24 * 3600                 # a temporary directory of a live process this old is stale
_FORCE_HINT = ("move it out of {dir}, choose another directory with -o, or pass --force to "
               "write the report into {dir} anyway (files setpoint did not write are kept)")


def _sha256(path: Path) -> str:
    import hashlib
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _listed(out: Path) -> dict[str, str] | None:
    """The manifest's {relative path: sha256}, or None without a readable one."""
    import json
    try:
        doc = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        files = doc["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(files, dict) or not all(isinstance(v, str) for v in files.values()):
        return None
    return files


def _entries(out: Path) -> list[str]:
    """Every file, link and directory under ``out``, relative, sorted."""
    found = []
    for root, dirs, files in os.walk(out):
        rel = Path(root).relative_to(out)
        found += [(rel / name).as_posix() for name in dirs + files]
    return sorted(found)


def directory_blocker(out: str | Path) -> str | None:
    """Why ``out`` may not be replaced without --force (the first path that blocks, and
    why), or None: it is not there, it is empty, or setpoint wrote all of it as it is."""
    out = Path(out)
    if not out.is_dir():
        return None
    entries = [e for e in _entries(out) if e != MANIFEST]
    if not entries:
        return None
    listed = _listed(out)
    if listed is None:
        return (f"{out / entries[0]}: already exists, and {out} has no {MANIFEST} (setpoint "
                "did not write this directory, or an older setpoint did)")
    parents = {p.as_posix() for rel in listed for p in Path(rel).parents}
    for rel in entries:
        p = out / rel
        if p.is_symlink():
            return f"{p}: already exists, a link that setpoint did not write"
        if p.is_dir():
            if rel not in parents:
                return f"{p}: already exists, a directory that setpoint did not write"
        elif rel not in listed:
            return f"{p}: already exists, and setpoint did not write it (not in {MANIFEST})"
        elif _sha256(p) != listed[rel]:
            return f"{p}: changed since setpoint wrote it"
    return None


def check_directory(out: str | Path, force: bool) -> Path:
    """Before the work: ``out`` can be written as a whole (or, with ``force``, into)."""
    out = check_output(out, force, directory=True)
    remove_stale_temporaries(out)
    blocker = None if force else directory_blocker(out)
    if blocker is not None:
        raise OutputExistsError(blocker, hint=_FORCE_HINT.format(dir=out))
    return out


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(out: str | Path) -> None:
    """Temporary directories of ``out`` that a killed run left behind: ours by name
    (``.NAME.setpoint-tmp-PID-...``) and owner, and their process gone (or a day old)."""
    import shutil
    import time
    out = Path(out)
    prefix = f".{out.name}{_TEMP}"
    try:
        candidates = [e for e in out.parent.iterdir() if e.name.startswith(prefix)]
    except OSError:
        return
    for entry in candidates:
        try:
            st = entry.lstat()
            pid = int(entry.name[len(prefix):].split("-", 1)[0])
        except (OSError, ValueError):
            continue
        if not entry.is_dir() or entry.is_symlink() or st.st_uid != os.getuid():
            continue
        if pid == os.getpid() or _alive(pid) and time.time() - st.st_mtime < _STALE_S:
            continue                     # a run is writing this report right now
        shutil.rmtree(entry, ignore_errors=True)


def _temporary_beside(out: Path) -> Path:
    import secrets
    return out.parent / f".{out.name}{_TEMP}{os.getpid()}-{secrets.token_hex(4)}"


def _exchange(a: Path, b: Path) -> bool:
    """Swap two paths in one step (Linux renameat2 RENAME_EXCHANGE); False where the
    system or the file system cannot."""
    import ctypes
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    return renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0


def _swap_into_place(tmp: Path, out: Path) -> None:
    import shutil
    with interrupts_deferred():
        if not out.exists():
            os.rename(tmp, out)
        elif _exchange(tmp, out):
            shutil.rmtree(tmp, ignore_errors=True)      # it holds the previous report now
        else:
            old = _temporary_beside(out)
            os.rename(out, old)
            os.rename(tmp, out)
            shutil.rmtree(old, ignore_errors=True)
        fsync_directory(out.parent)


def _manifest(sums: dict[str, str]) -> str:
    from .jsonencode import dumps
    return dumps({"schema": "setpoint.report-manifest/1",
                       "note": "written by setpoint: a rerun replaces this directory while "
                               "every file listed here is unchanged and nothing else is in it",
                       "files": dict(sorted(sums.items()))}, indent=1) + "\n"


def _write_tree(root: Path, files: dict[str, str | bytes]) -> None:
    import hashlib
    sums = {}
    for rel, data in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        raw = data if isinstance(data, bytes) else data.encode("utf-8")
        with open(p, "wb") as fh:
            fh.write(raw)
            fh.flush()
            os.fsync(fh.fileno())
        sums[rel] = hashlib.sha256(raw).hexdigest()
    (root / MANIFEST).write_text(_manifest(sums), encoding="utf-8")


def write_directory(out: str | Path, files: dict[str, str | bytes], *,
                    force: bool = False) -> list[Path]:
    """``files`` ({relative path: content}) as the directory ``out``, with a manifest.
    Built beside ``out`` and swapped into place; with ``force``, a directory holding
    files setpoint did not write gets the files one by one instead (theirs stay), as
    does the working directory itself."""
    import shutil
    out = check_output(Path(os.path.abspath(out)), force, directory=True)
    remove_stale_temporaries(out)
    blocker = directory_blocker(out)
    if blocker is not None and not force:
        raise OutputExistsError(blocker, hint=_FORCE_HINT.format(dir=out))
    # the working directory (-o .) or one above it is not renamed under this process
    in_use = Path.cwd().resolve().is_relative_to(out.resolve())
    if blocker is not None or in_use:
        written = [write_atomic(out / rel, data, force=True) for rel, data in files.items()]
        sums = {**(_listed(out) or {}), **{rel: _sha256(out / rel) for rel in files}}
        write_atomic(out / MANIFEST, _manifest(sums), force=True)
        return written
    tmp = _temporary_beside(out)
    try:
        tmp.mkdir()
        _write_tree(tmp, files)
        fsync_directory(tmp)
        _swap_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / rel for rel in files]
