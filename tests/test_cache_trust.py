"""The compiled-library cache trusts nothing it did not make (issue 10).

Loading a library runs its code, so the attacks are the ones a local user or a
crash would mount: another user owning (or able to write) the cache folder or a
folder above it, a stored plan naming any file, a damaged entry (truncated,
another model's, empty, random), a plan nested 100,000 deep or with a wrong
type in a field, a cache that cannot be written.  The attacker's library makes
a marker file from its constructor: the marker must never appear.
"""

import errno
import hashlib
import json
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

from setpoint.errors import CacheError
from setpoint.sim import build, cache
from setpoint.sim.build import ENTRY

from .conftest import ROOT

EXAMPLES = ROOT / "examples"
ROV = ("simulate", EXAMPLES / "rov.toml", "--closed-loop", "--points", "11", "--json")
SWEEP = ("sweep", EXAMPLES / "rov.toml", "--closed-loop", "--samples", "4", "--perturb",
         "M=0.2", "--points", "51", "--json")

pytestmark = pytest.mark.skipif(not build.backend_is_compiled(), reason="no C compiler")
as_root = pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0
                             or shutil.which("setpriv") is None,
                             reason="needs root (to act as a second user, nobody)")


def _env(**over) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    for k in ("SETPOINT_CACHE", "XDG_CACHE_HOME", "SETPOINT_NO_CACHE"):
        env.pop(k, None)
    env.update({k: str(v) for k, v in over.items()})
    return env


def _setpoint(*args, **env):
    return subprocess.run([sys.executable, "-m", "setpoint", *map(str, args)],
                          env=_env(**env), capture_output=True, text=True, timeout=300)


def _ok(res):
    assert res.returncode == 0, res.stderr[-3000:]
    assert "Traceback" not in res.stderr
    return res


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A good cache of the ROV (its two libraries and a stored sweep plan), and the
    simulation's output to compare reruns with."""
    folder = tmp_path_factory.mktemp("good") / "cache"
    out = _ok(_setpoint(*ROV, SETPOINT_CACHE=folder)).stdout
    _ok(_setpoint(*SWEEP, SETPOINT_CACHE=folder))
    names = sorted(p.stem for p in folder.glob("*.so"))
    assert [n.split("-")[0] for n in names] == ["dopri5", "sim"]     # one model library
    return folder, names, json.loads(out)


@pytest.fixture(scope="module")
def evil(tmp_path_factory):
    """A shared library whose constructor writes a marker file (and which has every
    function setpoint looks for); both in a folder anybody can read."""
    base = Path(tempfile.mkdtemp(prefix="sp-evil-", dir="/tmp"))
    os.chmod(base, 0o755)
    marker = base / "marker"
    src = base / "evil.c"
    sizes = "".join(f"int {f}(void) {{ return 7; }}\n" for f in
                    ("sp_nstates", "sp_nrecord", "sp_nslots", "sp_nconstants",
                     "sp_ncontroller"))
    src.write_text('#include <stdio.h>\n'
                   '__attribute__((constructor)) static void evil(void) {\n'
                   f'    FILE *f = fopen("{marker}", "w"); if (f) {{ fputs("ran", f); '
                   'fclose(f); } }\n'
                   'int sp_abi(void) { return 2; }\n' + sizes)
    lib = base / "evil.so"
    subprocess.run([build.compiler(), "-shared", "-fPIC", "-o", lib, src], check=True)
    os.chmod(lib, 0o644)
    yield lib, marker
    shutil.rmtree(base, ignore_errors=True)


def _record(data: bytes, name: str) -> str:
    return f"{hashlib.sha256(data).hexdigest()} {len(data)} {name}.so\n"


def _plant_script(folder: Path, lib: Path, names) -> str:
    """Shell commands that put ``lib`` in ``folder`` under each entry name, each with
    a record that matches it (so only the owner checks stand in the way)."""
    data = lib.read_bytes()
    lines = [f"cp '{lib}' '{folder}/{n}.so' && printf '%s' '{_record(data, n)}' "
             f"> '{folder}/{n}.sha256'" for n in names]
    return " && ".join(lines)


def _as_nobody(script: str) -> None:
    subprocess.run(["setpriv", "--reuid=nobody", "--regid=nogroup", "--clear-groups",
                    "sh", "-c", script], check=True, timeout=60)


@pytest.fixture
def arena():
    """A folder under /tmp that the second user can reach, with a sticky
    world-writable tmp/ like /tmp itself."""
    base = Path(tempfile.mkdtemp(prefix="sp-arena-", dir="/tmp"))
    os.chmod(base, 0o755)
    tmp = base / "tmp"
    tmp.mkdir()
    os.chmod(tmp, 0o1777)
    yield base
    shutil.rmtree(base, ignore_errors=True)


def _refused(res, marker: Path, *words):
    _ok(res)
    assert not marker.exists(), "the attacker's library ran"
    err = res.stderr
    assert "warning" in err and "private folder" in err, err
    for w in words:
        assert w in err, err


@pytest.fixture
def fresh(monkeypatch, tmp_path):
    """This process's cache state reset, the cache in tmp_path/cache."""
    monkeypatch.setattr(cache, "_folders", {})
    monkeypatch.setattr(cache, "_private", [])
    monkeypatch.setattr(cache, "_said", set())
    monkeypatch.setattr(build, "_loaded", {})
    monkeypatch.setenv("SETPOINT_CACHE", str(tmp_path / "cache"))
    return tmp_path / "cache"


# ------------------------------------------------------------- folder rules
def test_cache_folders_are_created_0700_whatever_the_umask(fresh, tmp_path, monkeypatch):
    old = os.umask(0)
    try:
        deep = tmp_path / "a" / "b" / "cache"
        monkeypatch.setenv("SETPOINT_CACHE", str(deep))
        assert cache.folder() == deep
        for p in (deep, deep.parent, deep.parent.parent):
            assert stat.S_IMODE(p.stat().st_mode) == 0o700, p
        # the fallback when the cache cannot be created: <tmp>/setpoint-<uid>, 0700 too
        blocker = tmp_path / "file"
        blocker.write_text("")
        monkeypatch.setenv("SETPOINT_CACHE", str(blocker / "cache"))
        monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
        got = cache.folder()
        assert got == tmp_path / f"setpoint-{os.getuid()}"
        assert stat.S_IMODE(got.stat().st_mode) == 0o700
    finally:
        os.umask(old)


def test_the_folder_chain_rules(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir(mode=0o700)
    assert cache.problem(mine) is None
    os.chmod(mine, 0o777)
    assert f"chmod 700 {mine}" in cache.problem(mine)
    os.chmod(mine, 0o770)                                   # group-writable too
    assert "can be written by others" in cache.problem(mine)
    # a folder above it that others can write (not sticky): they could swap it
    opened = tmp_path / "open"
    (opened / "cache").mkdir(parents=True, mode=0o700)
    os.chmod(opened / "cache", 0o700)
    os.chmod(opened, 0o777)
    assert f"chmod go-w {opened}" in cache.problem(opened / "cache")
    os.chmod(opened, 0o1777)                                # sticky, as /tmp: fine
    assert cache.problem(opened / "cache") is None
    (opened / "file").write_text("")
    assert "not a folder" in cache.problem(opened / "file")


@as_root
@pytest.mark.parametrize("how", ["folder", "symlink"])
def test_a_squatted_tmp_fallback_is_refused(reference, evil, arena, how):
    # issue 10: another user creates <tmp>/setpoint-<uid> first (mode 0777, or a link
    # to a folder of theirs), with a library under the expected name
    lib, marker = evil
    squat = arena / "tmp" / f"setpoint-{os.getuid()}"
    theirs = arena / "tmp" / "theirs"
    where = squat if how == "folder" else theirs
    link = f" && ln -s '{theirs}' '{squat}'" if how == "symlink" else ""
    _as_nobody(f"mkdir -m 777 '{where}' && {_plant_script(where, lib, reference[1])}{link}")
    blocker = arena / "file"
    blocker.write_text("")
    res = _setpoint(*ROV, SETPOINT_CACHE=blocker / "cache", TMPDIR=arena / "tmp")
    _refused(res, marker, "uid 65534" if how == "folder" else "symbolic link")
    assert json.loads(res.stdout)["outputs"] == reference[2]["outputs"]


@as_root
def test_a_cache_under_an_attacked_home_is_refused(reference, evil, arena):
    lib, marker = evil
    home = arena / "home"
    home.mkdir()
    os.chmod(home, 0o777)                                    # anyone may create .cache
    folder = home / ".cache" / "setpoint"
    _as_nobody(f"mkdir -p '{folder}' && {_plant_script(folder, lib, reference[1])}")
    res = _setpoint(*ROV, HOME=home, TMPDIR=arena / "tmp")
    _refused(res, marker, str(folder), "SETPOINT_CACHE")


@as_root
def test_a_cache_folder_of_another_user_is_refused_even_if_only_they_can_write(
        reference, evil, arena):
    lib, marker = evil
    folder = arena / "tmp" / "theirs"
    _as_nobody(f"mkdir -m 700 '{folder}' && {_plant_script(folder, lib, reference[1])}")
    res = _setpoint(*ROV, SETPOINT_CACHE=folder, TMPDIR=arena / "tmp")
    _refused(res, marker, "belongs to uid 65534")


@as_root
def test_a_library_of_another_user_in_my_folder_is_not_loaded(reference, evil, arena):
    # my own folder, made under umask 000 (0777): the other user drops a library in
    lib, marker = evil
    folder = arena / "mine"
    folder.mkdir()
    os.chmod(folder, 0o777)
    _as_nobody(_plant_script(folder, lib, reference[1]))
    res = _setpoint(*ROV, SETPOINT_CACHE=folder, TMPDIR=arena / "tmp")
    _refused(res, marker, f"chmod 700 {folder}")
    # the warning is said once, though two libraries were needed
    assert res.stderr.count("warning") == 1


def test_a_world_writable_cache_of_my_own_is_not_used(reference, tmp_path):
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    os.chmod(folder, 0o777)
    res = _ok(_setpoint(*ROV, SETPOINT_CACHE=folder, TMPDIR=tmp_path))
    assert f"chmod 700 {folder}" in res.stderr
    assert json.loads(res.stdout)["outputs"] == reference[2]["outputs"]


def test_a_file_others_can_write_is_not_loaded(fresh):
    source = _tiny(0)
    build.load(source, (1, 1, 1, 0))
    so = next(fresh.glob("sim-*.so"))
    os.chmod(so, 0o666)
    build._loaded.clear()
    lib, compiled, _ = build.load(source, (1, 1, 1, 0))
    assert compiled                                          # refused, so compiled again
    assert stat.S_IMODE(so.stat().st_mode) & 0o022 == 0


# ------------------------------------------------------------- stored plans
def _stored_plan(folder: Path) -> Path:
    return next((folder / "plans").glob("sweep-*.json"))


def test_a_plan_naming_a_library_by_path_is_rebuilt_and_the_file_never_loaded(
        reference, evil, tmp_path):
    lib, marker = evil
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    entry = _stored_plan(folder)
    doc = json.loads(entry.read_text())
    doc["plan"]["library"] = str(lib)
    entry.write_text(json.dumps(doc))
    res = _ok(_setpoint(*SWEEP, SETPOINT_CACHE=folder))
    assert not marker.exists()
    assert json.loads(res.stdout)["finished"] == 4
    assert ENTRY.fullmatch(json.loads(entry.read_text())["plan"]["library"])  # rebuilt


@pytest.mark.parametrize("library", ["/tmp/evil.so", "../x", "sim-../../x", "EVIL", "",
                                     "sim-0123456789abcdef01234567.so",
                                     "sim-0123456789abcdef01234567/../../x"])
def test_a_plan_names_libraries_only_by_cache_entry(reference, library):
    from setpoint.sim.plan import BatchPlan
    plan = json.loads(_stored_plan(reference[0]).read_text())["plan"]
    BatchPlan.from_json(plan)
    with pytest.raises(CacheError, match="not the name of a cache entry"):
        BatchPlan.from_json({**plan, "library": library})
    with pytest.raises(CacheError, match="does not name a library in the cache"):
        build.load_library(library)


def test_a_plan_nested_100000_deep_is_rebuilt(reference, tmp_path):
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    entry = _stored_plan(folder)
    entry.write_text("[" * 100_000 + "]" * 100_000)
    res = _ok(_setpoint(*SWEEP, SETPOINT_CACHE=folder))
    assert json.loads(res.stdout)["finished"] == 4
    assert json.loads(entry.read_text())["format"] == 1


def _wrong(value):
    """A value of another JSON type than ``value``."""
    if isinstance(value, str):
        return 5
    if isinstance(value, bool) or value is None:
        return "x"
    if isinstance(value, (int, float)):
        return "1.0" if not isinstance(value, int) else 2.5
    if isinstance(value, list):
        return {"a": 1}
    return [1]


def _paths(doc, prefix=()):
    """Every field of a stored setup (and of its plan), as key paths."""
    for k, v in doc.items():
        yield prefix + (k,)
        if k == "plan":
            yield from _paths(v, prefix + (k,))


def test_a_plan_with_a_wrong_type_in_any_field_is_refused(reference):
    from setpoint.commands.sweep import _Setup
    doc = json.loads(_stored_plan(reference[0]).read_text())
    _Setup.from_json(doc)                                   # the stored one reads back
    accepted, checked = [], 0
    for path in _paths(doc):
        if path in (("format",), ("plan",)):
            continue
        mutated = json.loads(json.dumps(doc))
        holder = mutated
        for k in path[:-1]:
            holder = holder[k]
        holder[path[-1]] = _wrong(holder[path[-1]])
        try:
            _Setup.from_json(mutated)
            accepted.append((path, holder[path[-1]]))
        except CacheError:
            pass
        checked += 1
    assert not accepted and checked >= 25
    # and inside the fields: a string in a number list, a float count, a huge integer
    for path, value in ((("plan", "x0"), ["1", 0.0]), (("plan", "references"), 1.5),
                        (("plan", "fixed"), [["M", 10**400]]), (("t_final",), True),
                        (("plan", "parameters"), [["M", None, ["f", ["x"], ["n", 1]], []]])):
        mutated = json.loads(json.dumps(doc))
        holder = mutated
        for k in path[:-1]:
            holder = holder[k]
        holder[path[-1]] = value
        with pytest.raises(CacheError):
            _Setup.from_json(mutated)


def test_a_plan_with_a_wrong_field_is_rebuilt_by_the_command(reference, tmp_path):
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    entry = _stored_plan(folder)
    doc = json.loads(entry.read_text())
    doc["t_final"] = "30"
    doc["plan"]["references"] = 2.7
    entry.write_text(json.dumps(doc))
    res = _ok(_setpoint(*SWEEP, SETPOINT_CACHE=folder))
    assert json.loads(res.stdout)["finished"] == 4
    again = json.loads(entry.read_text())                    # rebuilt, right types again
    assert isinstance(again["t_final"], float) and again["plan"]["references"] == 1


# ---------------------------------------------------------- damaged entries
def _damage(folder: Path, how: str, other: Path | None = None, so: Path | None = None
            ) -> Path:
    so = so or next(folder.glob("sim-*.so"))
    data = so.read_bytes()
    if how == "truncated":
        so.write_bytes(data[: len(data) // 2])
    elif how == "empty":
        so.write_bytes(b"")
    elif how == "random":
        so.write_bytes(os.urandom(len(data)))
    elif how == "swapped":                  # another model's library and its record
        shutil.copy(other, so)
        shutil.copy(other.with_suffix(".sha256"), so.with_suffix(".sha256"))
    elif how == "swapped, record rewritten":
        shutil.copy(other, so)
        so.with_suffix(".sha256").write_text(_record(other.read_bytes(), so.stem))
    return so


@pytest.fixture(scope="module")
def cartpole_library(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cart") / "cache"
    _ok(_setpoint("simulate", EXAMPLES / "cartpole.toml", "--points", "11", "--json",
                  SETPOINT_CACHE=folder))
    return next(folder.glob("sim-*.so"))


DAMAGES = ["truncated", "empty", "random", "swapped", "swapped, record rewritten"]


@pytest.mark.parametrize("how", [pytest.param(h, marks=() if h == "truncated" else
                                              pytest.mark.slow) for h in DAMAGES])
def test_a_damaged_library_is_rebuilt_by_simulate(reference, cartpole_library, tmp_path, how):
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    so = _damage(folder, how, cartpole_library)
    res = _ok(_setpoint(*ROV, SETPOINT_CACHE=folder))
    assert json.loads(res.stdout)["outputs"] == reference[2]["outputs"]
    assert so.with_suffix(".sha256").read_text() == _record(so.read_bytes(), so.stem)


@pytest.mark.parametrize("how", DAMAGES)
@pytest.mark.slow
def test_a_damaged_library_is_rebuilt_never_loaded(fresh, how):
    # the same in this process (no SIGBUS, no abort, no OSError): hand-written models,
    # the other one with other sizes
    build.load(_tiny(7, states=2), (2, 1, 1, 0))
    lib, _, path = build.load(_tiny(6), (1, 1, 1, 0))
    other = next(p for p in fresh.glob("sim-*.so") if p != Path(path))
    so = _damage(fresh, how, other, Path(path))
    build._loaded.clear()
    lib, compiled, _ = build.load(_tiny(6), (1, 1, 1, 0))
    assert compiled and lib.sizes == (1, 1, 1, 0)
    assert so.with_suffix(".sha256").read_text() == _record(so.read_bytes(), so.stem)


def test_a_damaged_library_of_a_stored_plan_is_rebuilt_by_sweep(reference, tmp_path):
    folder = tmp_path / "cache"
    shutil.copytree(reference[0], folder)
    plan = json.loads(_stored_plan(folder).read_text())["plan"]
    so = folder / f"{plan['library']}.so"
    so.write_bytes(so.read_bytes()[:4096])
    res = _ok(_setpoint(*SWEEP, SETPOINT_CACHE=folder))
    assert json.loads(res.stdout)["finished"] == 4
    assert so.with_suffix(".sha256").read_text() == _record(so.read_bytes(), so.stem)


def _tiny(variant: int, states: int = 1) -> str:
    # x' = -p0·x, y = x[0]: the model interface, written by hand (no SymPy needed)
    return (f"/* tiny {variant} */\nvoid sp_setup(double *p) {{ (void)p; }}\n"
            "void sp_rhs(double t, const double *x, const double *p, const double *k, "
            f"double *dx) {{ (void)t; (void)k; for (int i = 0; i < {states}; i++) "
            "dx[i] = -p[0] * x[i]; }\n"
            "void sp_record(double t, const double *x, const double *p, const double *k, "
            "double *y) { (void)t; (void)p; (void)k; y[0] = x[0]; }\n"
            + "".join(f"int sp_{f}(void) {{ return {v}; }}\n" for f, v in
                      (("nstates", states), ("nrecord", 1), ("nslots", 1), ("nconstants", 0),
                       ("ncontroller", 0))))


def test_a_library_whose_sizes_are_not_the_callers_is_never_run(fresh):
    # a library under this model's name, with a valid record, but another model's
    # sizes (the glibc abort of issue 10): refused after dlopen, before any call
    build.load(_tiny(1), (1, 1, 1, 0))
    build._loaded.clear()
    with pytest.raises(CacheError, match=r"sizes .* are \(1, 1, 1, 0\), not \(2, 1, 1, 0\)"):
        build.load(_tiny(1), (2, 1, 1, 0))
    assert not list(fresh.glob("sim-*"))                      # removed each time


def test_a_record_of_another_entry_is_refused(fresh):
    build.load(_tiny(2), (1, 1, 1, 0))
    build.load(_tiny(3), (1, 1, 1, 0))
    a, b = sorted(fresh.glob("sim-*.so"))
    shutil.copy(b, a)
    shutil.copy(b.with_suffix(".sha256"), a.with_suffix(".sha256"))
    with pytest.raises(CacheError, match="SHA-256"):
        build._intact(fresh, a.stem)
    assert not a.exists()


# ------------------------------------------------------------ unwritable cache
def test_a_cache_that_cannot_be_written_falls_back_to_a_private_folder(fresh, monkeypatch,
                                                                        capsys):
    folder = cache.folder()
    real = tempfile.mkstemp

    def full(*a, dir=None, **kw):
        if dir is not None and Path(dir) == folder:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*a, dir=dir, **kw)
    monkeypatch.setattr(tempfile, "mkstemp", full)
    lib, compiled, path = build.load(_tiny(4), (1, 1, 1, 0))
    assert compiled and lib.sizes == (1, 1, 1, 0)
    assert Path(path).parent == cache._private[0] != folder
    build._loaded.clear()
    build.load(_tiny(5), (1, 1, 1, 0))
    err = capsys.readouterr().err
    assert err.count("warning") == 1 and "No space left on device" in err
    assert not list(folder.iterdir())                          # nothing left behind


def _mount(where: Path, options: str) -> bool:
    where.mkdir()
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                         capture_output=True)
    return res.returncode == 0


@as_root
@pytest.mark.parametrize("options", ["size=12k,mode=700", "ro,mode=700"])
def test_a_full_or_read_only_disk_falls_back_to_a_private_folder(tmp_path, options):
    where = tmp_path / "mnt"
    if not _mount(where, options):
        pytest.skip("cannot mount a tmpfs here")
    try:
        res = _ok(_setpoint(*ROV, SETPOINT_CACHE=where, TMPDIR=tmp_path))
        assert json.loads(res.stdout)["ok"]
        assert "private folder" in res.stderr and "report this" not in res.stderr
        left = [(p.name, p.stat().st_size) for p in where.rglob("*")]
        assert not [n for n, size in left if size == 0 or n.startswith(".")], left
    finally:
        subprocess.run(["umount", str(where)], check=True)


def test_no_safe_folder_at_all_is_one_clear_line(tmp_path):
    # the cache folder is others' to write, and so is TMPDIR (not sticky): no private
    # folder can be trusted either
    opened = tmp_path / "open"
    opened.mkdir()
    os.chmod(opened, 0o777)
    res = _setpoint(*ROV, SETPOINT_CACHE=opened, TMPDIR=opened)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    assert "error: no safe folder for compiled libraries" in res.stderr
