"""Run the node tools of tests/js/ (the Khronos glTF validator, Playwright + Debian's chromium).

`make test` installs them (`npm ci` from package-lock.json, `apt-get install chromium`); a missing
one fails the test with the command that installs it (no skips).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JS = os.path.join(REPO, "tests", "js")


def _need(condition: bool, what: str, how: str) -> None:
    if not condition:
        raise RuntimeError(f"{what} is missing: run `make test`, which runs `{how}`")


def node() -> str:
    exe = shutil.which("node")
    _need(exe is not None, "node", "apt-get install nodejs npm")
    for pkg in ("gltf-validator", "playwright-core"):
        _need(os.path.isdir(os.path.join(REPO, "node_modules", pkg)), f"node_modules/{pkg}", "npm ci")
    return exe


def validate_gltf(paths) -> list[dict]:
    """The validator's report for each file."""
    run = subprocess.run([node(), os.path.join(JS, "validate_gltf.js"), *map(str, paths)], capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    return [json.loads(line) for line in run.stdout.splitlines() if line.strip()]


def viewer_shots(page, outdir, times, width: int = 480, height: int = 360) -> dict:
    """Open ``page`` from file:// in headless chromium, screenshot the canvas at each t."""
    exe = os.environ.get("BIPCAD_CHROMIUM", "/usr/bin/chromium")
    _need(os.path.exists(exe), exe, "apt-get install chromium")
    run = subprocess.run([node(), os.path.join(JS, "viewer_shots.js"), str(page), str(outdir),
                          ",".join(repr(float(t)) for t in times), str(width), str(height)],
                         capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stderr[-4000:]
    return json.loads(run.stdout)


class Browser:
    """Headless Chromium driven one command at a time (tests/js/browser.js): ``goto``,
    ``eval``, ``wait``, ``drag``, ``fill``, ``shot``, ``log``; a failed command raises."""

    def __init__(self, width: int = 800, height: int = 600):
        exe = os.environ.get("BIPCAD_CHROMIUM", "/usr/bin/chromium")
        _need(os.path.exists(exe), exe, "apt-get install chromium")
        self.proc = subprocess.Popen([node(), os.path.join(JS, "browser.js"), str(width), str(height)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, bufsize=1)

    def __call__(self, op: str, **kw):
        self.proc.stdin.write(json.dumps(dict(kw, op=op)) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"the browser stopped: {self.proc.stderr.read()[-3000:]}")
        out = json.loads(line)
        if not out["ok"]:
            raise AssertionError(f"browser {op}: {out['error']}")
        return out.get("value")

    def eval(self, js: str):
        return self("eval", js=js)

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self("close")
            except (RuntimeError, BrokenPipeError, OSError):
                pass
            try:
                self.proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def notebook_shots(page, outdir, plan, width: int = 800) -> dict:
    """Open ``page`` (a notebook's HTML outputs) from file:// in headless chromium; per iframe,
    screenshot its viewer's canvas at each t of ``plan`` (a list of lists of t, one per iframe)."""
    exe = os.environ.get("BIPCAD_CHROMIUM", "/usr/bin/chromium")
    _need(os.path.exists(exe), exe, "apt-get install chromium")
    plan_file = os.path.join(str(outdir), "plan.json")
    with open(plan_file, "w") as fh:
        json.dump(plan, fh)
    run = subprocess.run([node(), os.path.join(JS, "notebook_shots.js"), str(page), str(outdir), plan_file,
                          str(width)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-4000:]
    return json.loads(run.stdout)
