"""Hostile input, round three (issue 30): what an output folder or a web page can make bipcad do.

* The output folder's lock (``.bipcad.lock``) is never followed, truncated or
  written into unless this run made it: a link, a FIFO or a folder there is
  refused with one line (without hanging on the FIFO); a lock left by a run
  that has ended is removed and made anew, so a hard link to a user's file
  there leaves the file as it was.
* ``bipcad edit`` answers only requests for its own address (the Host header:
  no DNS rebinding), from its own page (the Origin header, the WebSocket
  upgrade above all) and with the run's token (the URL it prints). That URL
  answers with a redirect to ``/`` that leaves the token in an HttpOnly,
  SameSite=Strict cookie (no token in the address bar, its history or a copied
  link); the cookie alone then serves every route, a wrong one is refused as a
  wrong token is, and a valid one does not get another site's page in.
"""
from __future__ import annotations

import base64
import http.client
import http.cookies
import json
import os
import re
import signal
import subprocess
import sys

import pytest

from bipcad import BipcadError, shapes
from bipcad.io.transactions import LOCK_NAME, Busy, Transaction

KNOWN = b"the user's file: bipcad must leave these bytes as they are\n"


def _cli(*argv, cwd, timeout=120):
    return subprocess.run([sys.executable, "-m", "bipcad.cli", *map(str, argv)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


def _error_line(run) -> str:
    """The one ``bipcad: error:`` line of a refused run (status 2, no traceback)."""
    assert run.returncode == 2, (run.returncode, run.stdout, run.stderr)
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("bipcad: error: "), run.stderr
    return lines[0]


@pytest.fixture
def controls(tmp_path):
    """Two convex control files (a run on them is fast)."""
    paths = []
    for i, (size, centre) in enumerate([((2, 1, 1), (4, 0, 0)), ((1, 2, 1), (0, 4, 0))]):
        p = tmp_path / f"box{i}.stl"
        shapes.box(size, center=centre).to_trimesh().export(p)
        paths.append(str(p))
    return paths


# -------------------------------------------------------------------- lock
@pytest.mark.parametrize("dangling", [False, True])
def test_a_symlink_lock_is_refused_and_its_target_left_alone(tmp_path, controls, dangling):
    target = tmp_path / "precious.txt"
    if not dangling:
        target.write_bytes(KNOWN)
    out = tmp_path / "out"
    out.mkdir()
    os.symlink(target, out / LOCK_NAME)
    line = _error_line(_cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path))
    assert f"{out / LOCK_NAME} is a symbolic link, not a bipcad lock file; remove it" in line, line
    if dangling:
        assert not os.path.lexists(target)  # nothing made through the link either
    else:
        assert target.read_bytes() == KNOWN
    assert os.path.islink(out / LOCK_NAME) and sorted(os.listdir(out)) == [LOCK_NAME]  # no frame, no staging


def test_a_fifo_lock_is_refused_without_blocking(tmp_path, controls):
    out = tmp_path / "out"
    out.mkdir()
    os.mkfifo(out / LOCK_NAME)
    run = _cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path, timeout=60)  # a hang fails here
    line = _error_line(run)
    assert f"{out / LOCK_NAME} is a named pipe (FIFO), not a bipcad lock file; remove it" in line, line
    assert sorted(os.listdir(out)) == [LOCK_NAME]


def test_a_folder_lock_is_refused(tmp_path):
    (tmp_path / LOCK_NAME).mkdir()
    with Transaction() as txn, pytest.raises(BipcadError, match=r"is a folder, not a bipcad lock file; remove it"):
        txn.folder(tmp_path)
    assert os.listdir(tmp_path) == [LOCK_NAME] and os.listdir(tmp_path / LOCK_NAME) == []


def test_a_stale_lock_is_taken_over_without_writing_into_it(tmp_path, controls):
    """A killed run's lock goes and a new one is made: a hard link to a user's file there is
    only unlinked (the old code truncated the file and wrote its pid into it)."""
    precious = tmp_path / "precious.txt"
    precious.write_bytes(KNOWN)
    out = tmp_path / "out"
    out.mkdir()
    os.link(precious, out / LOCK_NAME)
    run = _cli("morph", *controls, "-t", "0.5", "-o", out, "-q", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert precious.read_bytes() == KNOWN
    assert os.stat(precious).st_nlink == 1  # the link in out/ went with the run's own lock
    assert not os.path.lexists(out / LOCK_NAME) and any(n.endswith(".stl") for n in os.listdir(out))


def test_the_lock_made_holds_this_runs_pid_and_still_refuses_a_second_run(tmp_path):
    (tmp_path / LOCK_NAME).write_text("12345\n")  # a run that has ended
    with Transaction() as first:
        first.folder(tmp_path)
        assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
        with Transaction() as second, pytest.raises(Busy, match=rf"\(pid {os.getpid()}\) is writing there"):
            second.folder(tmp_path)
        assert (tmp_path / LOCK_NAME).read_text() == f"{os.getpid()}\n"
    assert os.listdir(tmp_path) == []


def test_a_lock_replaced_under_a_run_is_not_removed_by_it(tmp_path):
    other = tmp_path / "other.txt"
    other.write_bytes(KNOWN)
    with Transaction() as txn:
        txn.folder(tmp_path)
        os.replace(tmp_path / LOCK_NAME, tmp_path / "moved")
        os.symlink(other, tmp_path / LOCK_NAME)
    assert os.path.islink(tmp_path / LOCK_NAME) and other.read_bytes() == KNOWN  # not ours: left there


# -------------------------------------------------------------- bipcad edit
EDIT_MODEL = '''
from bipcad import shapes


def controls(size: float = 1.0):
    return [shapes.box((size, 1, 1), center=(0, 0, 0)), shapes.box((1, 2, 1), center=(4, 0, 0))]
'''


@pytest.fixture(scope="module")
def editing(tmp_path_factory):
    """A ``bipcad edit`` server as a user starts it: (port, token, the URL it printed, its log)."""
    folder = tmp_path_factory.mktemp("edit")
    (folder / "model.py").write_text(EDIT_MODEL)
    log = folder / "server.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-m", "bipcad.cli", "edit", "model.py", "--port", "0"],
                                stdout=subprocess.PIPE, stderr=err, text=True, cwd=folder)
        try:
            line = proc.stdout.readline()
            found = re.search(r" at (http://127\.0\.0\.1:(\d+)/\?token=([\w-]{40,})) \(parameters: size\)", line)
            assert found, (line, log.read_text())
            yield int(found.group(2)), found.group(3), found.group(1), log
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


ZERO = "%5B%5B0,0,0%5D,%5B0,0,0%5D%5D"  # the offsets [[0, 0, 0], [0, 0, 0]] in a URL


def _get(port: int, path: str, headers=None):
    """``(status, headers, body)`` of a GET to the server (``Host`` and ``Origin`` as given)."""
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
    try:
        conn.request("GET", path, headers=headers or {})
        r = conn.getresponse()
        return r.status, dict(r.getheaders()), r.read()
    finally:
        conn.close()


def _upgrade(port: int, path: str, origin: str | None, host: str | None = None, cookie: str | None = None) -> int:
    """The status of a WebSocket upgrade of ``path`` (101: it is open) as a browser page sends it."""
    headers = {"Upgrade": "websocket", "Connection": "Upgrade", "Sec-WebSocket-Version": "13",
               "Sec-WebSocket-Key": base64.b64encode(os.urandom(16)).decode("ascii")}
    if origin is not None:
        headers["Origin"] = origin
    if host is not None:
        headers["Host"] = host
    if cookie is not None:
        headers["Cookie"] = cookie
    return _get(port, path, headers)[0]


def _cookie(port: int, value: str) -> str:
    """The Cookie header a browser sends with the token's cookie holding ``value``."""
    return f"bipcad-edit-{port}={value}"


def _refused(reply, *words) -> str:
    """The one line of a 403 (it says each of ``words``)."""
    status, _, body = reply
    assert status == 403, (status, body[:200])
    text = body.decode("utf-8")
    assert text.count("\n") == 1 and text.startswith("bipcad edit: refused: "), text
    assert "Traceback" not in text and all(w in text for w in words), text
    return text


def test_edit_moves_the_token_from_the_url_into_a_cookie(editing):
    """The printed URL answers 303 to ``/`` (no token there) setting the token's cookie."""
    port, token, url, _ = editing
    status, headers, body = _get(port, url.split(f":{port}", 1)[1])
    assert status == 303, (status, body[:300])
    assert headers["Location"] == "/" and token not in body.decode("utf-8")
    assert headers["Cache-Control"] == "no-store" and headers["Referrer-Policy"] == "no-referrer"
    raw = headers["Set-Cookie"]
    attributes = sorted(a.strip() for a in raw.split(";")[1:])
    assert attributes == ["HttpOnly", "Path=/", "SameSite=Strict"], raw  # no Secure (http), no lifetime
    jar = http.cookies.SimpleCookie(raw)
    assert list(jar) == [f"bipcad-edit-{port}"] and jar[f"bipcad-edit-{port}"].value == token, raw
    # a wrong token in the URL, with the right cookie: to / as well, but it never becomes the cookie
    status, headers, _ = _get(port, "/?token=wrong", {"Cookie": _cookie(port, token)})
    assert status == 303 and headers["Location"] == "/" and "Set-Cookie" not in headers, headers


def test_edit_serves_the_cookie_alone(editing):
    port, token, _, _ = editing
    cookie = {"Cookie": _cookie(port, token)}
    status, headers, body = _get(port, "/", cookie)
    assert status == 200 and b"<canvas" in body, (status, body[:300])
    assert token.encode() not in body  # the page holds no token: its socket and its fetches carry the cookie
    assert headers["Referrer-Policy"] == "no-referrer"
    status, _, body = _get(port, f"/exact?t=0.5&offsets={ZERO}", dict(cookie, Origin=f"http://127.0.0.1:{port}"))
    assert status == 200 and json.loads(body).get("faces", 0) > 0, body[:300]
    status, headers, body = _get(port, f"/export?t=0.5&format=stl&offsets={ZERO}", cookie)
    assert status == 200 and len(body) > 84 and "attachment" in headers["Content-Disposition"], (status, body[:300])
    for origin in (None, f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
        assert _upgrade(port, "/ws", origin, cookie=cookie["Cookie"]) == 101, origin
    # among the other cookies a browser keeps for 127.0.0.1 (another server's, of another port)
    status, _, _ = _get(port, "/", {"Cookie": f"bipcad-edit-1=x; theme=dark; {_cookie(port, token)}"})
    assert status == 200


@pytest.mark.parametrize("cookie", ["wrong", "{short}", "{token}x", "%C3%A9"])
def test_edit_refuses_a_wrong_cookie_as_a_wrong_token(editing, cookie):
    port, token, _, log = editing
    cookie = _cookie(port, cookie.format(token=token, short=token[:-1]))
    for route in ("/", f"/exact?t=0.5&offsets={ZERO}", "/export?t=0.5&format=stl"):
        text = _refused(_get(port, route, {"Cookie": cookie}), "a wrong token", "open the URL bipcad edit printed")
        sep = "&" if "?" in route else "?"
        assert text == _refused(_get(port, f"{route}{sep}token=wrong")), route  # the same line, word for word
        assert token not in text
    assert _upgrade(port, "/ws", f"http://127.0.0.1:{port}", cookie=cookie) == 403
    assert "refused a request: a wrong token" in log.read_text()


@pytest.mark.parametrize("cookie", ["bipcad-edit-1={token}", "bipcad-edit={token}", "token={token}",
                                    "bipcad-edit-{port}=", "\"bipcad-edit-{port}", "=;;="])
def test_edit_refuses_another_cookie_as_no_token(editing, cookie):
    """The right token under another server's name (another port) is not this server's cookie;
    an empty or a broken Cookie header is no token (403 and one line, not a server error)."""
    port, token, _, _ = editing
    cookie = cookie.format(port=port, token=token)
    for route in ("/", "/exact?t=0.5", "/export?t=0.5&format=stl"):
        text = _refused(_get(port, route, {"Cookie": cookie}), "no token", "open the URL bipcad edit printed")
        assert token not in text
    assert _upgrade(port, "/ws", None, cookie=cookie) == 403


def test_edit_answers_the_token_in_the_query(editing):
    """Scripts give ``?token=``: every route takes it, no cookie needed."""
    port, token, _, _ = editing
    status, _, body = _get(port, f"/export?t=0.5&format=stl&offsets={ZERO}&token={token}")
    assert status == 200 and len(body) > 84, (status, body[:300])
    for host in (f"127.0.0.1:{port}", f"localhost:{port}", f"LOCALHOST:{port}"):
        status, _, body = _get(port, f"/exact?t=0.5&offsets={ZERO}&token={token}",
                               {"Host": host, "Origin": f"http://{host}"})
        assert status == 200 and json.loads(body).get("faces", 0) > 0, (host, body[:300])
    for origin in (None, f"http://127.0.0.1:{port}", f"http://localhost:{port}"):
        assert _upgrade(port, f"/ws?token={token}", origin) == 101, origin


@pytest.mark.parametrize("host", ["attacker.example:{port}", "attacker.example", "127.0.0.1:1", "",
                                  "127.0.0.1.attacker.example:{port}"])
def test_edit_refuses_a_foreign_host(editing, host):
    """A DNS-rebinding page reaches 127.0.0.1 under its own name: its Host header says so."""
    port, token, _, _ = editing
    host = host.format(port=port)
    for path in (f"/?token={token}", f"/export?t=0.5&format=stl&token={token}", f"/exact?t=0&token={token}"):
        _refused(_get(port, path, {"Host": host}), f"the Host {host!r} is not this server",
                 "open the URL bipcad edit printed")
    for path in ("/", "/export?t=0.5&format=stl", "/exact?t=0"):  # nor with the token's cookie
        _refused(_get(port, path, {"Host": host, "Cookie": _cookie(port, token)}), f"the Host {host!r} is not")
    assert _upgrade(port, f"/ws?token={token}", f"http://{host}", host=host) == 403
    assert _upgrade(port, "/ws", f"http://{host}", host=host, cookie=_cookie(port, token)) == 403


@pytest.mark.parametrize("origin", ["http://attacker.example", "null", "https://127.0.0.1:{port}",
                                    "http://127.0.0.1:1", "http://127.0.0.1:{port}.attacker.example"])
def test_edit_refuses_another_sites_page(editing, origin):
    """Any page the user visits may open ``ws://127.0.0.1:PORT/ws``: its Origin says whose it is."""
    port, token, _, log = editing
    origin = origin.format(port=port)
    assert _upgrade(port, f"/ws?token={token}", origin) == 403  # not 101: no socket to drive the server
    _refused(_get(port, f"/ws?token={token}", {"Origin": origin}), f"a page of {origin!r} may not use this server")
    _refused(_get(port, f"/export?t=0.5&format=stl&token={token}", {"Origin": origin}), "only its own page")
    cookie = _cookie(port, token)  # the right cookie does not let another site's page in either
    assert _upgrade(port, "/ws", origin, cookie=cookie) == 403
    for path in ("/", "/ws", f"/exact?t=0.5&offsets={ZERO}", "/export?t=0.5&format=stl"):
        _refused(_get(port, path, {"Origin": origin, "Cookie": cookie}), f"a page of {origin!r} may not use")
    assert f"refused a request: a page of {origin!r}" in log.read_text()  # the user sees it on the terminal


@pytest.mark.parametrize("query", ["", "?token=", "?token=wrong", "?token={short}", "?token=%C3%A9%00",
                                   "?t=0.5&tok={token}"])
def test_edit_refuses_a_request_without_the_token(editing, query):
    port, token, _, _ = editing
    query = query.format(token=token, short=token[:-1])
    word = "a wrong token" if "token=" in query and query != "?token=" else "no token"
    for route in ("/", "/exact", "/export", "/model.py"):
        text = _refused(_get(port, route + query), word, "open the URL bipcad edit printed")
        assert token not in text  # never told
    assert _upgrade(port, "/ws" + query, f"http://127.0.0.1:{port}") == 403
