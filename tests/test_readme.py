"""The READMEs run as written (issue 14, item 3).

Every shell and Python block of README.md, models/README.md and each plugin's
README runs in order, as a reader would run them from the repository's root: in
one fresh temporary folder per README (never the working tree), the shell blocks
in one terminal session (a ``cd`` carries over to the next block), each Python
block as its own script in the current folder. The folder holds a copy of the
repository's ``models/`` (the model files the commands name); everything else a
README needs it makes itself. Fenced blocks tagged ``sh``/``bash``/``shell`` and
indented blocks are shell, ``python`` blocks Python; other tags (``text``,
``openscad``) are not run. A block may be marked not run with an HTML comment just
before it, ``<!-- readme-test: not run (why) -->``: only the set-up blocks
(``make ...``) are, and that is checked.
"""
from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import time

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
READMES = ["README.md", "models/README.md", *sorted(os.path.relpath(p, REPO) for p in
                                                    glob.glob(os.path.join(REPO, "plugins", "*", "README.md")))]
SHELL, PYTHON = ("sh", "shell", "bash", "console", ""), ("python", "py", "python3")
NOT_RUN = re.compile(r"<!--\s*readme-test:\s*not run\b.*-->")
#: seconds a README may take, all its blocks together: a guard against an example that grows slow
#: (an 11-frame STEP morph of Fig. 4, a verify of the tori), not a benchmark. README.md takes about
#: 40 s on 2 cores, 85 s while other test runs share them; models/README.md 20 s, the OpenSCAD one 10 s
BUDGET = 240.0


def blocks(text: str) -> list[dict]:
    """The code blocks of a Markdown text, in order: ``{"lang", "code", "line", "run"}``.

    Fenced blocks (````` or ``~~~``) keep their info string's first word as ``lang``;
    indented blocks (four spaces, after a blank line, not inside a list) get ``lang``
    ``""`` (shell, the convention of these READMEs). ``run`` is False for a block
    marked ``<!-- readme-test: not run ... -->`` on the line before it.
    """
    lines = text.split("\n")
    out, i, last = [], 0, ""  # last: the last non-blank line before the current one
    while i < len(lines):
        line = lines[i]
        fence = re.match(r"^(\s*)(`{3,}|~{3,})\s*([\w+-]*)", line)
        if fence:
            indent, mark, lang = fence.groups()
            body, j = [], i + 1
            while j < len(lines) and not lines[j].strip().startswith(mark):
                body.append(lines[j][len(indent):] if lines[j].startswith(indent) else lines[j])
                j += 1
            out.append({"lang": lang.lower(), "code": "\n".join(body) + "\n", "line": i + 1,
                        "run": not NOT_RUN.search(last)})
            last, i = "```", j + 1
            continue
        listed = re.match(r"^\s*([*+-]|\d+[.)])\s", last) or last.startswith((" ", "\t"))
        if line.startswith("    ") and line.strip() and (i == 0 or not lines[i - 1].strip()) and not listed:
            body, j = [], i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                body.append(lines[j][4:])
                j += 1
            while body and not body[-1].strip():
                body.pop()
            out.append({"lang": "", "code": "\n".join(body) + "\n", "line": i + 1, "run": not NOT_RUN.search(last)})
            last, i = body[-1], j
            continue
        if line.strip():
            last = line
        i += 1
    return out


def test_blocks_are_found_as_markdown_has_them():
    text = ("Intro:\n\n    bipcad info A.stl\n    bipcad info B.stl\n\n* a list\n    continued\n\n"
            "```python\nprint(1)\n```\n\n<!-- readme-test: not run (set-up) -->\n```sh\nmake demo\n```\n"
            "```text\nS(t)\n```\n")
    found = blocks(text)
    assert [(b["lang"], b["code"], b["run"]) for b in found] == [
        ("", "bipcad info A.stl\nbipcad info B.stl\n", True), ("python", "print(1)\n", True),
        ("sh", "make demo\n", False), ("text", "S(t)\n", True)]


def test_only_set_up_blocks_are_left_out():
    for name in READMES:
        with open(os.path.join(REPO, name), encoding="utf-8") as fh:
            for b in blocks(fh.read()):
                if not b["run"]:
                    commands = [ln for ln in b["code"].splitlines() if ln.strip() and not ln.startswith("#")]
                    assert commands and all(re.match(r"make( [\w-]+)*\s*(#.*)?$", c) for c in commands), \
                        f"{name}:{b['line']}: only set-up blocks (make ...) may be left out, not {b['code']!r}"


def _environment(home: str) -> dict:
    env = dict(os.environ)
    env["PATH"] = os.path.dirname(sys.executable) + os.pathsep + env.get("PATH", "")
    env["HOME"] = home  # a tool that writes to ~ writes in the test's folder
    env.pop("PYTHONPATH", None)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def _mentioned(names: list[str]) -> set[str]:
    """Top-level names of the repository that the READMEs mention (what a block run in the
    wrong place would write)."""
    words = set()
    for name in names:
        with open(os.path.join(REPO, name), encoding="utf-8") as fh:
            words.update(re.findall(r"[\w.-]+", fh.read()))
    return words


def _listing(words: set[str]) -> set[str]:
    out = set()
    for folder in ("", "models", *(os.path.relpath(p, REPO) for p in glob.glob(os.path.join(REPO, "plugins", "*")))):
        base = os.path.join(REPO, folder)
        if os.path.isdir(base):
            out.update(os.path.join(folder, n) for n in os.listdir(base) if n in words)
    return out


@pytest.mark.parametrize("readme", READMES)
def test_readme_runs_as_written(readme, tmp_path):
    with open(os.path.join(REPO, readme), encoding="utf-8") as fh:
        found = [b for b in blocks(fh.read()) if b["run"] and b["lang"] in SHELL + PYTHON]
    assert found, f"{readme}: no shell or Python block"
    work = tmp_path / "work"
    work.mkdir()
    shutil.copytree(os.path.join(REPO, "models"), work / "models",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    scripts = tmp_path / "scripts"
    scripts.mkdir()
    env = _environment(str(tmp_path / "home"))
    (tmp_path / "home").mkdir()
    words = _mentioned([readme])
    before = _listing(words)
    cwd, start, spent = str(work), time.perf_counter(), []
    for k, b in enumerate(found):
        where = f"{readme}:{b['line']}"
        if b["lang"] in PYTHON:
            script = scripts / f"block{k}.py"
            script.write_text(b["code"])
            argv = [sys.executable, str(script)]
        else:
            state = scripts / f"block{k}.cwd"
            script = scripts / f"block{k}.sh"
            script.write_text("set -e -o pipefail\n" + b["code"] + f"\npwd > {state}\n")
            argv = ["bash", str(script)]
        t0 = time.perf_counter()
        run = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
        spent.append((time.perf_counter() - t0, where))
        assert run.returncode == 0, (f"{where}: the {'Python' if b['lang'] in PYTHON else 'shell'} block failed "
                                     f"(exit {run.returncode}):\n{b['code']}\n--- stdout\n{run.stdout[-3000:]}\n"
                                     f"--- stderr\n{run.stderr[-3000:]}")
        assert "Traceback" not in run.stderr, f"{where}: a traceback:\n{run.stderr[-3000:]}"
        if b["lang"] not in PYTHON:
            cwd = state.read_text().strip()
    took = time.perf_counter() - start
    assert _listing(words) == before, f"{readme}: its blocks wrote into the working tree"
    slow = ", ".join(f"{where} {s:.1f} s" for s, where in sorted(spent, reverse=True)[:3])
    assert took < BUDGET, f"{readme} took {took:.0f} s (budget {BUDGET:.0f} s); slowest: {slow}"
