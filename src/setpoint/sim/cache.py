"""The folder that holds compiled libraries and stored plans, and when it is trusted.

Loading a library runs its code (``dlopen`` runs its start-up functions), so
whoever can write the cache can run code as the user.  The rules are OpenSSH's
StrictModes: the cache folder belongs to the user and nobody else can write it;
every folder above it belongs to the user or root and nobody else can write it
(a sticky folder such as /tmp is fine: nobody can rename or remove another
user's entry in it); every file read from it belongs to the user (or root) and
nobody else can write it.  Folders setpoint creates are 0700 whatever the
umask.  A folder that fails these checks is not used: the run works in a fresh
private folder (``tempfile.mkdtemp``, removed at exit) and says once on stderr
what is wrong and how to fix it.  A trusted entry is still checked before it is
loaded (setpoint.sim.build: size, ELF header, the SHA-256 recorded when it was
built), since a crash or a full disk can damage it.

Location: $SETPOINT_CACHE, else $XDG_CACHE_HOME/setpoint, else
~/.cache/setpoint; if that cannot be created, <tmp>/setpoint-<uid>.
"""

from __future__ import annotations

import atexit
import os
import shutil
import stat
import sys
import tempfile
from pathlib import Path

from .._files import replaced_atomically
from ..errors import CacheError

_folders: dict[str, Path] = {}        # the location asked for → the folder this process uses
_private: list[Path] = []             # this process's private folder, once made
_said: set[str] = set()               # warnings already printed
_MAX_READ = 64 << 20                  # a library is ~100 kB, a plan a few MB at most


def requested() -> Path:
    """Where the cache should be (it may not exist, nor be usable)."""
    env = os.environ.get("SETPOINT_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "setpoint"


def _uid() -> int | None:
    return os.getuid() if hasattr(os, "getuid") else None


def problem(folder: Path) -> str | None:
    """Why ``folder`` cannot be trusted, with the fix, or None if it can."""
    uid = _uid()
    if uid is None:                    # no Unix owners (Windows): nothing to compare
        return None
    here = os.path.realpath(folder)
    own = True                         # the folder itself, then the ones above it
    while True:
        try:
            st = os.stat(here)
        except OSError as exc:
            return f"{here} cannot be examined ({exc.strerror})"
        if not stat.S_ISDIR(st.st_mode):
            return f"{here} is not a folder"
        if st.st_uid != uid and (own or st.st_uid != 0):
            return (f"{here} belongs to uid {st.st_uid}, not to you (uid {uid}), who could "
                    f"put code in it (fix: remove it, or set SETPOINT_CACHE to a folder of your own)")
        if st.st_mode & 0o022 and (own or not st.st_mode & stat.S_ISVTX):
            fix = f"chmod 700 {here}" if own else f"chmod go-w {here}"
            return (f"{here} can be written by others (mode {stat.S_IMODE(st.st_mode):04o}), "
                    f"who could put code in it (fix: {fix})")
        parent = os.path.dirname(here)
        if parent == here:
            return None
        here, own = parent, False


def make(folder: Path) -> None:
    """Create ``folder`` and any missing folder above it, each 0700 (umask or not)."""
    missing = []
    p = Path(os.path.abspath(folder))
    while not p.exists():
        missing.append(p)
        p = p.parent
    for q in reversed(missing):
        try:
            os.mkdir(q, 0o700)
        except FileExistsError:
            continue                   # another process made it: problem() judges it
        os.chmod(q, 0o700)
    if not folder.is_dir():
        raise NotADirectoryError(f"{folder} is not a folder")


def say(text: str) -> None:
    """A warning on stderr, once per process."""
    if text not in _said:
        _said.add(text)
        print(f"setpoint: warning: {text}", file=sys.stderr)


def _resolve(want: Path) -> Path:
    try:
        make(want)
        return want
    except OSError:                    # no home, a read-only one: the temporary folder
        pass
    uid = _uid()
    fallback = Path(tempfile.gettempdir()) / f"setpoint-{uid if uid is not None else 'user'}"
    try:
        make(fallback)
        if os.path.islink(fallback):   # made by someone else, pointing anywhere
            return use_private(f"{fallback} is a symbolic link (fix: remove it)", want)
        return fallback
    except OSError as exc:
        return use_private(f"cannot create {want} nor {fallback} ({exc.strerror})", want)


def folder() -> Path:
    """The folder this process reads and writes its cache in, checked now: the one
    asked for, or a private one (with a warning saying why)."""
    want = requested()
    got = _folders.get(str(want))
    if got is None:
        got = _folders[str(want)] = _resolve(want)
    why = problem(got)
    if why is not None:
        if is_private(got):
            raise CacheError(f"no safe folder for compiled libraries: {why}",
                             hint="set TMPDIR or SETPOINT_CACHE to a folder only you can write")
        got = use_private(f"not using the cache folder: {why}", want)
    return got


def is_private(path: Path) -> bool:
    return bool(_private) and path == _private[0]


def use_private(why: str, want: Path | None = None) -> Path:
    """Switch this process to its private folder (made now if need be), saying why."""
    if not _private:
        path = Path(tempfile.mkdtemp(prefix="setpoint-"))
        atexit.register(shutil.rmtree, path, True)
        _private.append(path)
    say(f"{why}; this run compiles into a private folder ({_private[0]}), removed at exit")
    _folders[str(requested() if want is None else want)] = _private[0]
    return _private[0]


def read(path: Path, limit: int = _MAX_READ) -> bytes:
    """A cache file's bytes, if it is a regular file that belongs to the user (or
    root) and nobody else can write; OSError (CacheError) otherwise."""
    fd = open_checked(path)
    try:
        size = os.fstat(fd).st_size
        if size > limit:
            raise CacheError(f"{path} is larger than any cache entry")
        return os.pread(fd, size + 1, 0)
    finally:
        os.close(fd)


def open_checked(path: Path) -> int:
    """A read-only descriptor of a trusted cache file (see ``read``)."""
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0) \
        | getattr(os, "O_CLOEXEC", 0)
    fd = os.open(path, flags)
    st = os.fstat(fd)
    uid = _uid()
    why = None
    if not stat.S_ISREG(st.st_mode):
        why = "is not a regular file"
    elif uid is not None and st.st_uid not in (uid, 0):
        why = f"belongs to uid {st.st_uid}, not to you"
    elif st.st_mode & 0o022:
        why = f"can be written by others (mode {stat.S_IMODE(st.st_mode):04o})"
    if why is not None:
        os.close(fd)
        raise CacheError(f"{path} {why}")
    return fd


def write(path: Path, data: bytes) -> None:
    """Atomically (a temporary file renamed over ``path``), mode 0600; OSError if the
    folder cannot be written, with nothing left behind."""
    with replaced_atomically(path, "wb", 0o600) as fh:
        fh.write(data)
