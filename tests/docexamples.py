"""The examples of the documentation (docs/**/*.md), run as a user would run them.

A page's fenced blocks, by language:
- ``console``: lines ``$ command`` (continued by lines starting ``> ``, as a shell
  prompts them) are run by sh, each in a shell of its own (no variables carried over),
  in one scratch directory per page (holding a copy of
  examples/), with ``setpoint`` this checkout's; the lines after a command are its
  shown output: each must be a line of the real output (stdout, then stderr), in
  order, where ``...`` on a line of its own skips any lines and ``...`` inside a line
  stands for any text (timings). A command whose shown output has no ``error:`` must
  exit 0; one that shows an error must not.
- ``pycon``: run as a doctest (ELLIPSIS, NORMALIZE_WHITESPACE) in the same directory,
  one namespace per page; ``python``: executed there, must not raise.
- ``toml``: a complete model (it has ``name`` and ``[model]``) must load; any other
  TOML must parse. ``json``: must parse, unless it elides with ``...``.
- ``sh``, ``bash``, ``shell``, ``dockerfile``: not run (set-up on another machine, a
  cluster); each must follow an HTML comment ``<!-- not run: why -->``, which also
  skips a block of any other language, so that none is left unchecked silently.
"""
from __future__ import annotations

import doctest
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
NEEDS_MARK = {"sh", "bash", "shell", "dockerfile"}
NOT_RUN = re.compile(r"<!--\s*not run:\s*\S.*?-->\s*$", re.S)
FENCE = re.compile(r"^(?P<indent> *)(?P<fence>```+)(?P<info>[^\n`]*)\n(?P<body>.*?)^(?P=indent)(?P=fence)\s*$",
                   re.M | re.S)


@dataclass(frozen=True)
class Block:
    page: Path
    line: int
    language: str
    text: str
    before: str          # the page's text before the block (for the not-run marker)

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def pages() -> list[Path]:
    return sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    out = []
    for m in FENCE.finditer(text):
        info = m.group("info").strip()
        language = info.strip("{}").split()[0] if info else ""
        if info.startswith("{"):          # a MyST directive: {code-block} console
            parts = info.split(None, 1)
            language = parts[1].strip() if len(parts) > 1 and parts[0] == "{code-block}" else ""
        out.append(Block(page, text.count("\n", 0, m.start()) + 1, language, m.group("body"),
                         text[:m.start()]))
    return out


def is_slow(page: Path) -> bool:
    return "<!-- slow:" in page.read_text()


# ------------------------------------------------------------------ console blocks

def commands(block: Block) -> list[tuple[str, list[str]]]:
    """(command, shown output lines) in the order of the block."""
    out: list[tuple[str, list[str]]] = []
    for line in block.text.splitlines():
        if line.startswith("$ "):
            out.append((line[2:], []))
        elif line.startswith("> ") or line == ">":
            if not out:
                raise AssertionError(f"{block.where}: a continuation line before any command")
            out[-1] = (out[-1][0] + "\n" + line[2:], out[-1][1])
        elif out:
            out[-1][1].append(line.rstrip())
        elif line.strip():
            raise AssertionError(f"{block.where}: output before any '$ ' command: {line!r}")
    return out


def scratch(tmp: Path) -> dict[str, str]:
    """A directory like a checkout's (examples/), and the environment that runs this
    checkout's setpoint there."""
    shutil.copytree(ROOT / "examples", tmp / "examples")
    bin_dir = tmp / ".bin"
    bin_dir.mkdir()
    wrapper = bin_dir / "setpoint"
    wrapper.write_text(f'#!/bin/sh\nexec "{sys.executable}" -m setpoint "$@"\n')
    wrapper.chmod(0o755)
    for name in ("python", "python3"):      # the interpreter running the tests, in any venv
        (bin_dir / name).symlink_to(sys.executable)
    env = dict(os.environ)
    env.update(PATH=f"{bin_dir}{os.pathsep}{env['PATH']}", COLUMNS="88",
               PYTHONPATH=str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", ""),
               SETPOINT_CACHE=env.get("SETPOINT_CACHE", str(tmp / ".cache")))
    return env


def _pattern(line: str) -> re.Pattern:
    return re.compile(".*".join(re.escape(part) for part in line.split("...")) + r"\Z")


def check_output(shown: list[str], actual: list[str]) -> str | None:
    """None when every shown line is found in order (see the module's docstring),
    else what is missing."""
    i = 0
    skipping = False
    for want in shown:
        if want.strip() == "...":
            skipping = True
            continue
        if not want.strip():
            continue
        pat = _pattern(want)
        while i < len(actual) and not pat.match(actual[i]):
            if not skipping and actual[i].strip():
                # lines may only be left out where the page says '...'
                return f"expected {want!r}, got {actual[i]!r}"
            i += 1
        if i == len(actual):
            return f"missing line {want!r}"
        i += 1
        skipping = False
    return None


def run_console(block: Block, cwd: Path, env: dict[str, str], timeout: float = 600) -> None:
    for command, shown in commands(block):
        r = subprocess.run(["sh", "-c", command], cwd=cwd, env=env, capture_output=True,
                           text=True, timeout=timeout)
        actual = [ln.rstrip() for ln in (r.stdout + r.stderr).splitlines()]
        expects_error = any("error:" in ln for ln in shown)
        if expects_error != (r.returncode != 0):
            raise AssertionError(f"{block.where}: `{command}` exited {r.returncode}"
                                 f"{' (the page shows an error)' if expects_error else ''}:\n"
                                 + "\n".join(actual[-30:]))
        problem = check_output(shown, actual)
        if problem:
            raise AssertionError(f"{block.where}: `{command}`: {problem}\nthe output was:\n"
                                 + "\n".join(actual))


# ------------------------------------------------------------------ the other blocks

def run_pycon(block: Block, cwd: Path, globs: dict) -> None:
    parser = doctest.DocTestParser()
    test = parser.get_doctest(block.text, globs, block.where, str(block.page), block.line)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    old = os.getcwd()
    os.chdir(cwd)
    try:
        report = []
        runner.run(test, out=report.append, clear_globs=False)
    finally:
        os.chdir(old)
    globs.update(test.globs)        # DocTest works on a copy: later blocks see these names
    if runner.failures:
        raise AssertionError("".join(report))


def run_python(block: Block, cwd: Path, globs: dict) -> None:
    old = os.getcwd()
    os.chdir(cwd)
    try:
        exec(compile(block.text, block.where, "exec"), globs)
    finally:
        os.chdir(old)


def check_toml(block: Block) -> None:
    data = tomllib.loads(block.text)
    if "name" in data and "model" in data:
        from setpoint import model_from_text
        model_from_text(block.text, block.where)


def check_json(block: Block) -> None:
    if "..." not in block.text:
        json.loads(block.text)


def check_not_run(block: Block) -> None:
    if not NOT_RUN.search(block.before.rstrip() + "\n"):
        raise AssertionError(f"{block.where}: a ```{block.language} block is not run: mark it "
                             "with <!-- not run: why --> just before it, or make it a console block")


def run_page(page: Path, tmp: Path) -> int:
    """Run every example of ``page``; the number of blocks checked."""
    env = scratch(tmp)
    globs: dict = {"__name__": "__docs__"}
    sys.path.insert(0, str(ROOT / "src"))
    checked = 0
    # the Python examples run setpoint too (subprocess, or the library): the same
    # environment as the console blocks
    keys = ("SETPOINT_CACHE", "PATH", "PYTHONPATH", "COLUMNS")
    saved = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: env[k] for k in keys})
    try:
        for b in blocks(page):
            if b.language in NEEDS_MARK or NOT_RUN.search(b.before.rstrip() + "\n"):
                check_not_run(b)        # set-up for another machine (a cluster, a shell)
                checked += 1
                continue
            kind = {"console": run_console, "pycon": run_pycon, "python": run_python,
                    "toml": check_toml, "json": check_json}.get(b.language)
            if kind is None:
                continue
            if kind is run_console:
                kind(b, tmp, env)
            elif kind in (run_pycon, run_python):
                kind(b, tmp, globs)
            else:
                kind(b)
            checked += 1
    finally:
        sys.path.remove(str(ROOT / "src"))
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return checked


if __name__ == "__main__":          # python tests/docexamples.py docs/page.md: show real output
    import tempfile
    for arg in sys.argv[1:]:
        with tempfile.TemporaryDirectory() as d:
            env = scratch(Path(d))
            for b in blocks(Path(arg).resolve()):
                if b.language == "console":
                    for command, _ in commands(b):
                        r = subprocess.run(["sh", "-c", command], cwd=d, env=env,
                                           capture_output=True, text=True)
                        print(f"$ {command}\n{r.stdout}{r.stderr}[exit {r.returncode}]")
