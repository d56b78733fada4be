"""Take the README's picture of ``bipcad edit models/fig4.py`` (docs/edit.png).

Run from the repository root after ``make test`` (it needs the CAD set, node's
playwright-core and Debian's chromium, as the tests do)::

    .venv/bin/python docs/edit_screenshot.py

It starts the server on a free port, opens the page in headless Chromium,
shows the controls, drags the sphere up by 60 pixels, sets t = 0.4 and saves
the page as docs/edit.png.
"""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(REPO, "tests"))

from _node import Browser  # noqa: E402


def main() -> int:
    bipcad = os.path.join(os.path.dirname(sys.executable), "bipcad")
    proc = subprocess.Popen([bipcad, "edit", os.path.join(REPO, "models", "fig4.py"), "--port", "0"],
                            stdout=subprocess.PIPE, text=True)
    try:
        url = re.search(r"(http://127\.0\.0\.1:\d+/\?token=[\w-]+)", proc.stdout.readline()).group(1)
        b = Browser(1000, 640)
        try:
            b("goto", url=url)
            b("wait", js="window.bipcad.live() && window.bipcad.live().connected")
            b.eval("window.bipcad.setT(0.4); window.bipcad.showControls(true)")
            x, y = b.eval("window.bipcad.project([3.5, 0, 0])")
            b("drag", **{"from": [x, y], "to": [x, y - 60], "steps": 6})
            b("shot", path=os.path.join(HERE, "edit.png"))
        finally:
            b.close()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
    print("wrote docs/edit.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
