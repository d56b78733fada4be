"""``bipcad edit`` under faults (issue 30, items 19 and 7): bad requests and runaway models.

* Requests it cannot serve -- ``/exact`` or ``/export`` before any good build, offsets
  with huge integers, deeply nested or huge-integer WebSocket messages, malformed
  request lines -- get a 4xx and one line, and the server's log has no traceback.
* The model's code runs in a child process with a time and a memory limit: a top level
  that loops for ever is stopped with one line and a fixed save is then built; SIGTERM
  during an endless ``controls()`` ends the server within 2 s leaving no child; a model
  calling ``os._exit`` is one line and the server serves on; a build past the memory
  limit is one line naming the limit.
"""
from __future__ import annotations

import asyncio
import http.client
import json
import os
import re
import select
import signal
import socket
import subprocess
import sys
import time

import pytest

GOOD = '''
from bipcad import shapes


def controls(size: float = 1.0, mb: int = 0):
    junk = bytearray(mb * 2**20)  # a page parameter that makes the build take memory
    return [shapes.box((size, 1, 1), center=(0, 0, 0)), shapes.box((1, 2, 1), center=(4, 0, 0))]
'''
LOOPING_TOP = "while True:\n    pass\n" + GOOD
ENDLESS_CONTROLS = GOOD.replace("    junk = ", "    while True:\n        pass\n    junk = ")
EXITING = GOOD.replace("    junk = ", "    import os\n    os._exit(3)\n    junk = ")
# posix._exit is not the os._exit a model run stands in for (bipcad.cli.modelfile): the process ends
CRASHING = GOOD.replace("    junk = ", "    import posix\n    posix._exit(3)\n    junk = ")
FAILING = GOOD.replace("    junk = ", "    raise ValueError('no build yet')\n    junk = ")
ZERO = "%5B%5B0,0,0%5D,%5B0,0,0%5D%5D"


class Server:
    """A ``bipcad edit`` run as a user starts it, with its log."""

    def __init__(self, folder, text, *options):
        self.model, self.log = folder / "model.py", folder / "server.log"
        self.model.write_text(text)
        self._err = open(self.log, "w")
        self.proc = subprocess.Popen([sys.executable, "-m", "bipcad.cli", "edit", "model.py", "--port", "0",
                                      *options], stdout=subprocess.PIPE, stderr=self._err, text=True, cwd=folder)
        ready, _, _ = select.select([self.proc.stdout], [], [], 90)  # a server that never listens fails here
        line = self.proc.stdout.readline() if ready else ""
        found = re.search(r" at http://127\.0\.0\.1:(\d+)/\?token=([\w-]{40,}) ", line)
        assert found, (line, self.log.read_text())
        self.port, self.token = int(found.group(1)), found.group(2)

    def text(self) -> str:
        return self.log.read_text()

    def wait_log(self, pattern: str, timeout: float = 60.0) -> str:
        """The log once ``pattern`` (a regex) appears in it."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if re.search(pattern, self.text()):
                return self.text()
            time.sleep(0.1)
        raise AssertionError(f"{pattern!r} not in the log:\n{self.text()[-3000:]}")

    def get(self, path: str):
        """``(status, text)`` of a GET of ``path`` with the token (``/?token=`` redirects to ``/``
        setting the token's cookie: followed with it, as a browser does)."""
        status, headers, body = self._get(path + ("&" if "?" in path else "?") + f"token={self.token}")
        if status == 303:
            status, headers, body = self._get(headers["Location"], {"Cookie": headers["Set-Cookie"].split(";")[0]})
        return status, body

    def _get(self, path: str, headers=None):
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=30)
        try:
            conn.request("GET", path, headers=headers or {})
            r = conn.getresponse()
            return r.status, dict(r.getheaders()), r.read().decode("utf-8", "replace")
        finally:
            conn.close()

    def save(self, text: str) -> None:
        tmp = str(self.model) + ".tmp"
        with open(tmp, "w") as f:
            f.write(text)
        os.replace(tmp, self.model)

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._err.close()


@pytest.fixture
def start(tmp_path):
    servers = []

    def make(text, *options):
        servers.append(Server(tmp_path, text, *options))
        return servers[-1]

    yield make
    for s in servers:
        s.stop()


def _one_line(status, body, code_range=range(400, 500)):
    assert status in code_range, (status, body[:300])
    assert body.strip() and body.strip().count("\n") == 0 and "Traceback" not in body, body[:500]


def _no_traceback(server):
    assert "Traceback" not in server.text(), server.text()[-3000:]


def _socket_replies(port, token, messages, timeout=30.0):
    """The first reply of the page's socket to each message (skipping the "building" news and
    the error a new socket is greeted with)."""
    import aiohttp

    async def talk():
        out = []
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(f"http://127.0.0.1:{port}/ws?token={token}") as ws:
                for m in messages:
                    await ws.send_str(m)
                    while True:
                        reply = json.loads((await asyncio.wait_for(ws.receive(), timeout)).data)
                        if reply["type"] != "building" and not (reply["type"] == "error" and "params" in reply):
                            break
                    out.append(reply)
        return out

    return asyncio.run(talk())


# ---------------------------------------------------------------- item 19
def test_frames_before_any_good_build_are_a_4xx(start):
    s = start(FAILING)
    s.wait_log("no build yet")
    for path in (f"/exact?t=0.5&offsets={ZERO}", f"/export?t=0.5&format=stl&offsets={ZERO}"):
        status, body = s.get(path)
        _one_line(status, body)
        assert "no morph" in body, body
    _no_traceback(s)


def test_the_page_waits_for_a_model_that_does_not_build_yet(start):
    """``/`` before any good build: a page saying what is wrong (escaped: the model's
    message is not markup), which reloads itself, not a server error; once the file is
    fixed, the viewer."""
    s = start(FAILING.replace("'no build yet'", "'no build yet <b>'"))
    s.wait_log("no build yet")
    status, body = s.get("/")
    assert status == 503, (status, body[:300])
    assert "no build yet &lt;b&gt;" in body and "<b>" not in body, body
    assert '<meta http-equiv=refresh content=2>' in body and "Traceback" not in body, body
    s.save(GOOD)
    s.wait_log("built in")
    status, body = s.get("/")
    assert status == 200 and "<canvas" in body, (status, body[:300])
    _no_traceback(s)


def test_bad_frame_requests_are_a_4xx(start):
    s = start(GOOD)
    s.wait_log("built in")
    big = "1" + "0" * 400
    deep = "[" * 2000 + "]" * 2000  # past json's recursion limit, within the request line's 8190 bytes
    for offsets in (f"%5B%5B{big},0,0%5D,%5B0,0,0%5D%5D", deep, "%5B%5B0,0,0%5D%5D"):
        for route in ("/exact?t=0.5", "/export?t=0.5&format=stl"):
            status, body = s.get(f"{route}&offsets={offsets}")
            _one_line(status, body)
            assert "bad frame request" in body, body[:300]
    _one_line(*s.get(f"/exact?t=1e999&offsets={ZERO}"))
    assert s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200  # and a good one still works
    _no_traceback(s)


def test_bad_socket_messages_are_one_line(start):
    s = start(GOOD)
    s.wait_log("built in")
    big = "1" + "0" * 400
    messages = ["[" * 100000 + "]" * 100000,
                json.dumps({"type": "params", "values": {"size": int(big)}}),
                json.dumps({"type": "params", "values": {"mb": int(big)}}),
                '{"type": "params", "values": {"size": ' + "9" * 5000 + "}}",
                json.dumps({"type": "turns", "turns": [{"rotation": [int(big), 0, 0], "scale": 1}] * 2}),
                json.dumps([1, 2])]
    replies = _socket_replies(s.port, s.token, messages)
    for m, r in zip(messages, replies):
        assert r["type"] == "error" and r["message"].startswith("bad request from the page"), (m[:80], r)
        assert "\n" not in r["message"] and len(r["message"]) < 600, r
    assert s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200  # it serves on
    _no_traceback(s)


@pytest.mark.parametrize("line", [b"GARBAGE\r\n\r\n", b"GET /\x01 HTTP/1.1\r\nHost: x\r\n\r\n",
                                  b"GET / HTTP/9.x\r\n\r\n", b"\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03\r\n\r\n"])
def test_malformed_request_lines_are_a_4xx(start, line):
    s = start(GOOD)
    s.wait_log("built in")
    with socket.create_connection(("127.0.0.1", s.port), timeout=10) as c:
        c.sendall(line)
        reply = b""
        while chunk := c.recv(65536):
            reply += chunk
    head, _, body = reply.partition(b"\r\n\r\n")
    status = int(head.split()[1])
    _one_line(status, body.decode("utf-8", "replace"))
    time.sleep(0.3)
    _no_traceback(s)
    lines = [x for x in s.text().splitlines() if "request" in x and "built" not in x]
    assert len(lines) <= 1 and all(x.startswith("bipcad edit: ") for x in lines), s.text()


# ---------------------------------------------------------------- item 7
def _children(pid: int) -> set[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    out = set()
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                stat = open(f"/proc/{name}/stat").read()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                out.add(int(name))
    return out


def _alive(pids) -> set[int]:
    """Those of ``pids`` still running (not ended, nor a zombie waiting to be reaped)."""
    out = set()
    for p in pids:
        try:
            state = open(f"/proc/{p}/stat").read().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            out.add(p)
    return out


def test_a_top_level_that_loops_is_stopped_and_a_fix_is_built(start):
    s = start(LOOPING_TOP, "--model-timeout", "2")  # the server starts, and listens
    text = s.wait_log(r"model\.py: still running after 2 s; stopped \(raise --model-timeout\)")
    assert text.count("still running after 2 s") == 1, text
    status, body = s.get(f"/exact?t=0.5&offsets={ZERO}")
    assert status == 409 and "still running after 2 s" in body, (status, body)
    s.save(GOOD)
    s.wait_log("built in", timeout=60)
    assert s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200
    _no_traceback(s)


def test_sigterm_during_an_endless_build_stops_everything(start):
    s = start(GOOD, "--model-timeout", "600")
    s.wait_log("built in")
    s.save(ENDLESS_CONTROLS)
    s.wait_log("changed: rebuilding")
    time.sleep(3)  # the model's process is in its endless controls()
    children = _children(s.proc.pid)
    assert children, "no model process"
    assert s.proc.poll() is None and s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200  # it serves meanwhile
    s.proc.send_signal(signal.SIGTERM)
    s.proc.wait(timeout=10)  # it ends (the endless build would never end it; no assertion on how fast)
    end = time.monotonic() + 2
    while _alive(children) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(children), _alive(children)
    assert "bipcad edit: stopped" in s.text()
    _no_traceback(s)


def test_a_model_that_exits_is_one_line_and_the_server_serves_on(start):
    s = start(GOOD)
    s.wait_log("built in")
    s.save(EXITING)  # os._exit is stood in for while the model runs: one line, the process lives
    text = s.wait_log(r"model\.py: controls\(\) called os\._exit\(3\) and gave no result")
    assert text.count("os._exit(3)") == 1, text
    assert s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200  # the last good morph stays
    s.save(CRASHING)  # the model's process really ends: one line, a fresh process builds the next
    text = s.wait_log(r"model\.py: the model ended its build process \(exit status 3\)")
    assert text.count("exit status 3") == 1, text
    assert s.get(f"/exact?t=0.5&offsets={ZERO}")[0] == 200
    s.save(GOOD.replace("size: float = 1.0", "size: float = 2.0"))
    s.wait_log(r"built in[\s\S]*built in", timeout=60)
    _no_traceback(s)


def test_a_build_past_the_memory_limit_is_one_line(start):
    s = start(GOOD, "--model-memory", "1500")
    s.wait_log("built in")
    reply, = _socket_replies(s.port, s.token, [json.dumps({"type": "params", "values": {"mb": 3000}})], timeout=60)
    assert reply["type"] == "error", reply
    assert "ran out of memory past the --model-memory limit of 1500 MB" in reply["message"], reply
    assert s.text().count("--model-memory limit of 1500 MB") == 1, s.text()
    reply, = _socket_replies(s.port, s.token, [json.dumps({"type": "params", "values": {"mb": 10}})], timeout=60)
    assert reply["type"] == "morph", reply  # a fresh process builds the next one
    _no_traceback(s)


def test_sigkill_of_the_server_ends_its_model_process(start):
    s = start(GOOD, "--model-timeout", "600")
    s.wait_log("built in")
    s.save(ENDLESS_CONTROLS)
    s.wait_log("changed: rebuilding")
    time.sleep(2)  # the model's process is in its endless controls()
    children = _children(s.proc.pid)
    assert children, "no model process"
    s.proc.kill()
    s.proc.wait(timeout=10)
    end = time.monotonic() + 3
    while _alive(children) and time.monotonic() < end:
        time.sleep(0.05)
    assert not _alive(children), _alive(children)  # PR_SET_PDEATHSIG: the model process and the tracker
