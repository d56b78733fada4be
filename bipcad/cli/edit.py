"""``bipcad edit MODEL.py``: the viewer served on localhost, rebuilt live.

The page is the standalone viewer (:mod:`bipcad.export.viewer`) with a
WebSocket back to this server. The model's ``controls(**params)`` parameters
become inputs (their defaults and types come from the signature, as
OpenSCAD's Customizer takes a file's variables); a changed input or a saved
model file rebuilds the BIP in a background process and pushes it to the
page, which keeps ``t``, the camera and the dragged offsets. A model error
is shown in the page and the last good morph stays. The page asks the server
for the exact ``S(t)`` at its ``t`` and offsets (the exact solid for
non-convex controls) and for STL / 3MF / STEP exports of it.

The server listens on 127.0.0.1 only and serves four fixed routes (``/``,
``/ws``, ``/exact``, ``/export``): no file of the folder is served, so
nothing outside it either. Every request must name this server in its Host
header (a DNS-rebinding page names its own), come from this server's page
when it says where it comes from (the Origin header: another site's page
opening the WebSocket says so) and carry the run's random token; anything
else gets 403 and one line. The token is in the URL the server prints, as
Jupyter's, and only there: that URL answers with a redirect to ``/`` setting
the token as an HttpOnly, SameSite=Strict cookie, which the page's requests
and its WebSocket carry from then on (:mod:`bipcad.cli.edit_guard`); a
script may still give ``?token=`` on any route. It is aiohttp (HTTP and
WebSocket) and watchfiles (the model file), both pinned in requirements.lock.
"""
from __future__ import annotations

import asyncio
import base64
import json
import os
import secrets
import sys
import time

import numpy as np

from bipcad.core.errors import BipcadError, InvalidParameter
from bipcad.cli.edit_child import DEFAULT_TIMEOUT, ModelRunner, Superseded
from bipcad.cli.edit_guard import refusal, welcome
from bipcad.cli.edit_http import WAITING_HEADERS, one_line_runner, waiting_page
from bipcad.cli.edit_model import checked_values, exact_frame

__all__ = ["EditServer", "serve", "cmd_edit"]

_WATCH_MS = 500  # the model file's stamp is looked at this often besides the watcher's events



class _BadRequest(InvalidParameter):
    """A frame request the server cannot take (400, one line)."""


def _b64(a, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype=dtype).tobytes()).decode("ascii")


class EditServer:
    """The live editing server of one model file.

    Parameters
    ----------
    path : str
        The model file (it defines ``controls(**params)``).
    host : str
        Only ``127.0.0.1`` or ``localhost``: the server is not for other machines.
    port : int
        0: a free port (see :attr:`port` once started).
    timeout : float
        Seconds one run of the model's code may take (``--model-timeout``).
    memory_mb : int, optional
        The model process's memory limit in MB (``--model-memory``; default half the machine's).

    Attributes
    ----------
    token : str
        This run's secret: every request carries it, in its cookie (set by the redirect
        that answers the URL :meth:`start` returns, which has it) or in ``?token=``.
    """

    def __init__(self, path: str, host: str = "127.0.0.1", port: int = 8765, timeout: float = DEFAULT_TIMEOUT,
                 memory_mb: int | None = None):
        if host not in ("127.0.0.1", "localhost"):
            raise InvalidParameter(f"bipcad edit listens on this machine only (127.0.0.1), not on {host!r}")
        if not os.path.isfile(path):
            raise BipcadError(f"{path}: no such model file")
        self.path, self.host, self.port = os.path.abspath(path), host, port
        self.runner = ModelRunner(self.path, timeout, memory_mb)  # every line of the model runs there
        self.params, self.values = [], {}  # read from the model (in its process) by start()
        self.overrides = {}  # the values set in the page
        self.turns = None  # the rotations and scales set in the page (bipcad.io.offsets.Turn per control)
        self.good = None  # the last good build
        self.error = None
        self.sockets = set()
        self.builds = 0
        self._building = False
        self._again = False
        self._exact_cache = {}
        self._runner = None
        self.token = secrets.token_urlsafe(32)
        self._seen = None  # the model file's stamp (mtime, size) when last read for a build
        self._watcher = None
        self._change = None  # the task reading the latest save

    # ------------------------------------------------------------ builds

    async def rebuild(self) -> None:
        """Build at the current values in the background process, then push the result
        (or the error) to every page; a request during a build runs once it ends."""
        if self._building:
            self._again = True
            return
        self._building = True
        try:
            while True:
                self._again = False
                await self._broadcast({"type": "building"})
                try:
                    out = await self.runner.call("build", self.path, dict(self.values), self.turns)
                except Superseded:  # a newer save stopped it: that one builds
                    pass
                except BipcadError as exc:  # the model's own mistake or a limit, shown in the page
                    self._report(str(exc))
                else:
                    self.good, self.error, self.builds = out, None, self.builds + 1
                    self._say(f"built in {out['seconds']:.2f} s: {out['summary']}")
                    self._exact_cache.clear()
                    await self._broadcast(self._morph_message())
                if not self._again:
                    break
        finally:
            self._building = False
        if self.error:
            await self._broadcast({"type": "error", "message": self.error})

    def _report(self, message: str) -> None:
        self.error = message
        self._say(f"error: {message} (the last good morph stays)")

    def _say(self, text: str) -> None:
        """A line on the terminal the server runs in (its log for the user)."""
        print(f"bipcad edit: {text}", file=sys.stderr, flush=True)

    def _morph_message(self) -> dict:
        g = self.good
        return {"type": "morph", "data": g["data"], "seconds": g["seconds"], "summary": g["summary"],
                "params": self._param_state()}

    def _param_state(self) -> list[dict]:
        return [dict(p, value=self.values[p["name"]]) for p in self.params]

    async def _broadcast(self, message: dict) -> None:
        text = json.dumps(message, separators=(",", ":"))
        for ws in list(self.sockets):
            try:
                await ws.send_str(text)
            except (ConnectionError, RuntimeError):
                self.sockets.discard(ws)

    # ------------------------------------------------------------ guard
    def refusal(self, request) -> str | None:
        """Why ``request`` is refused (one line), or None: it names this server (Host), comes
        from its page if it says where it comes from (Origin) and carries the run's token
        (its cookie or ``?token=``; :func:`bipcad.cli.edit_guard.refusal`)."""
        return refusal(request, self.host, self.port, self.token)

    def _guard(self):
        """The middleware that answers 403 (and one line) to every request :meth:`refusal` refuses."""
        from aiohttp import web

        @web.middleware
        async def guard(request, handler):
            why = self.refusal(request)
            if why is not None:
                self._say(f"refused a request: {why}")
                return web.Response(status=403, text=f"bipcad edit: refused: {why}\n", content_type="text/plain",
                                    headers={"X-Content-Type-Options": "nosniff"})
            return await handler(request)

        return guard

    # ------------------------------------------------------------ routes
    async def _page(self, request):
        from aiohttp import web

        from bipcad.export.viewer import page_html

        moved = welcome(request, self.port, self.token)  # /?token=...: to / with the token's cookie
        if moved is not None:
            return moved
        if self.good is None and self.error is None:
            await self.rebuild()
        if self.good is None:  # the user's model, not this server, is at fault: a page that waits for it
            return web.Response(status=503, text=waiting_page(self.path, self.error), content_type="text/html",
                                headers=WAITING_HEADERS)
        title = os.path.splitext(os.path.basename(self.path))[0]
        text = page_html(self.good["data"], title, live={"params": self._param_state()})
        # no Referer and no framing by another site's page (the page holds no token: its cookie suffices)
        return web.Response(text=text, content_type="text/html",
                            headers={"Referrer-Policy": "no-referrer", "X-Frame-Options": "DENY"})

    async def _socket(self, request):
        from aiohttp import WSMsgType, web

        ws = web.WebSocketResponse(heartbeat=30)
        await ws.prepare(request)
        self.sockets.add(ws)
        if self.error:
            await ws.send_str(json.dumps({"type": "error", "message": self.error, "params": self._param_state()}))
        try:
            async for msg in ws:
                if msg.type != WSMsgType.TEXT:
                    continue
                try:
                    m = json.loads(msg.data)
                    if m.get("type") == "turns":
                        from bipcad.io.offsets import parse_turns

                        n = len(self.good["controls"]) if self.good else None
                        self.turns = parse_turns({"turns": m.get("turns")}, n, "the page's turns")
                        asyncio.ensure_future(self.rebuild())
                    elif m.get("type") == "params":
                        given = dict(m.get("values", {}))
                        self.values = checked_values(self.params, dict(self.overrides, **given))
                        self.overrides.update(given)
                        asyncio.ensure_future(self.rebuild())
                except (ValueError, InvalidParameter, AttributeError, TypeError, RecursionError, OverflowError) as exc:
                    why = " ".join(str(exc).split())[:300]  # a deep or huge message: one short line
                    await ws.send_str(json.dumps({"type": "error", "message": f"bad request from the page: {why}"}))
        finally:
            self.sockets.discard(ws)
        return ws

    def _frame_args(self, request):
        from bipcad.io.offsets import parse_offsets

        try:
            t = float(request.query.get("t", "0"))
            offsets = parse_offsets(json.loads(request.query.get("offsets", "[]")), len(self.good["controls"]),
                                    "the page's offsets")
        except (ValueError, InvalidParameter, RecursionError, OverflowError, TypeError) as exc:
            raise _BadRequest(f"bad frame request: {' '.join(str(exc).split())[:300]}") from None
        if not np.isfinite(t):
            raise _BadRequest("bad frame request: t must be a finite number")
        return t, offsets

    def _not_built(self) -> str | None:
        """Why no frame can be made yet (one line), or None once a build is good."""
        if self.good is not None:
            return None
        return f"no morph is built yet ({self.error or 'the first build is running'}); fix the model and save it"

    async def _solid(self, request):
        t, offsets = self._frame_args(request)
        loop = asyncio.get_running_loop()
        start = time.perf_counter()
        mesh = await loop.run_in_executor(None, exact_frame, self.good["controls"], offsets, t, self._exact_cache)
        return t, mesh, time.perf_counter() - start

    async def _exact(self, request):
        from aiohttp import web

        if self._not_built():
            return web.json_response({"error": self._not_built()}, status=409)
        try:
            t, mesh, seconds = await self._solid(request)
        except _BadRequest as exc:
            return web.json_response({"error": str(exc)}, status=400)
        except BipcadError as exc:
            return web.json_response({"error": str(exc)})
        return web.json_response({"vertices": _b64(np.asarray(mesh.vertices).reshape(-1), "<f4"),
                                  "triangles": _b64(np.asarray(mesh.faces).reshape(-1), "<u4"),
                                  "faces": int(len(mesh.faces)), "t": t, "seconds": seconds})

    async def _export(self, request):
        from aiohttp import web

        from bipcad.export.frames import FORMATS, mesh_bytes

        fmt = request.query.get("format", "stl")
        if fmt not in FORMATS:
            return web.Response(status=400, text=f"unknown format {fmt[:40]!r}; choose one of {', '.join(FORMATS)}\n")
        if self._not_built():
            return web.Response(status=409, text=f"bipcad edit: {self._not_built()}\n")
        try:
            t, mesh, _ = await self._solid(request)
            name = f"{os.path.splitext(os.path.basename(self.path))[0]}-t{t:.3f}"
            body = await asyncio.get_running_loop().run_in_executor(None, mesh_bytes, mesh, fmt, name)
        except BipcadError as exc:
            return web.Response(status=400, text=f"{exc}\n")
        return web.Response(body=body, content_type="application/octet-stream",
                            headers={"Content-Disposition": f'attachment; filename="{name}.{fmt}"'})

    # ------------------------------------------------------------ life
    async def _watch(self, watching: asyncio.Event):
        """Rebuild whenever the model file changes: on the watcher's events, and on the file's
        stamp differing from the one last built (so a save before the watch was set up, or one
        the events miss, is built within ``_WATCH_MS``); ``watching`` is set once it watches."""
        from watchfiles import awatch

        folder, name = os.path.dirname(self.path), os.path.basename(self.path)
        # the folder, not the file: editors save by writing a new file and renaming it over the old one
        async for changes in awatch(folder, watch_filter=lambda change, p: os.path.basename(p) == name,
                                    debounce=200, step=50, rust_timeout=_WATCH_MS, yield_on_timeout=True):
            watching.set()
            if changes or self._stamp() != self._seen:
                self._say(f"{name} changed: rebuilding")
                self._newer_save()

    def _newer_save(self) -> None:
        """Read and build the saved file in a task of its own: the model's run for an older
        save (its parameters or its build) is stopped, so an endless one never holds up a fix."""
        self._seen = self._stamp()
        if self._change is not None and not self._change.done():
            self._change.cancel()
        self.runner.interrupt()
        self._change = asyncio.ensure_future(self._file_changed())

    def _stamp(self):
        try:
            st = os.stat(self.path)
            return st.st_mtime_ns, st.st_size
        except OSError:
            return None

    async def _file_changed(self) -> None:
        """Read the saved file's parameters and rebuild; again while the file changes under
        the build (a save during a build is never missed)."""
        while True:
            stamp = self._seen = self._stamp()
            if await self._read_parameters():
                await self.rebuild()
            if self._stamp() == stamp:
                return

    async def _read_parameters(self) -> bool:
        """Read the saved file's ``controls()`` parameters (in the model's process); False
        where that fails (reported) or a newer save stopped it."""
        try:
            self.params = await self.runner.call("parameters", self.path)
        except Superseded:
            return False
        except BipcadError as exc:
            self._report(str(exc))
            await self._broadcast({"type": "error", "message": self.error})
            return False
        # the values the page set stay (where the saved file still takes them); the others
        # follow the file's defaults
        for name, v in list(self.overrides.items()):
            try:
                checked_values(self.params, {name: v})
            except InvalidParameter:
                del self.overrides[name]
        self.values = checked_values(self.params, self.overrides)
        return True

    def app(self):
        """The aiohttp ``web.Application`` of the four routes (``/``, ``/ws``, ``/exact``, ``/export``),
        each behind the Host, Origin and token checks (:meth:`refusal`)."""
        from aiohttp import web

        app = web.Application(middlewares=[self._guard()])
        app.router.add_get("/", self._page)
        app.router.add_get("/ws", self._socket)
        app.router.add_get("/exact", self._exact)
        app.router.add_get("/export", self._export)
        return app

    async def start(self) -> str:
        """Start serving (and watching the model file); returns the page's URL, with the token
        (opened, it redirects to ``/`` and leaves the token in a cookie)."""
        from aiohttp import web

        self._seen = self._stamp()  # the file as the first build reads it: a later save is rebuilt
        if await self._read_parameters():
            await self.rebuild()
        self._runner = one_line_runner(self.app())
        await self._runner.setup()
        site = web.TCPSite(self._runner, self.host, self.port)
        await site.start()
        self.port = site._server.sockets[0].getsockname()[1]
        watching = asyncio.Event()
        self._watcher = asyncio.ensure_future(self._watch(watching))
        waiting = asyncio.ensure_future(watching.wait())
        await asyncio.wait([waiting, self._watcher], timeout=10, return_when=asyncio.FIRST_COMPLETED)
        waiting.cancel()
        if self._watcher.done():  # the watcher could not start: say why rather than serve unwatched
            self._watcher.result()
        return f"http://{self.host}:{self.port}/?token={self.token}"

    async def stop(self) -> None:
        """Stop serving, within a second whatever the model does: the model's process first
        (nothing waits on it then), the watcher, the sockets and the server."""
        self.runner.close()
        for task in (self._change, self._watcher):
            if task is not None:
                task.cancel()
        if self.sockets:
            await asyncio.wait([asyncio.ensure_future(ws.close()) for ws in list(self.sockets)], timeout=0.5)
        if self._runner is not None:
            await self._runner.cleanup()


def serve(path: str, port: int = 8765, ready=None, timeout: float = DEFAULT_TIMEOUT,
          memory_mb: int | None = None) -> None:
    """Run the editing server of a model file until interrupted (``bipcad edit``).

    Parameters
    ----------
    path : str
        The model file.
    port : int
        On 127.0.0.1; 0: a free one.
    ready : callable, optional
        ``ready(url, server)``, called once it listens.
    timeout, memory_mb : optional
        The model's limits (:class:`EditServer`).
    """

    import signal

    async def main():
        from bipcad.exact.warm import warm_in_background

        warm_in_background()  # the exact frames' kernels compile while the page loads, not in a request
        server = EditServer(path, port=port, timeout=timeout, memory_mb=memory_mb)
        url = await server.start()
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        # the loop's own handlers: a signal handler that raises would land inside whatever task
        # runs at that moment (a request, the file watcher), and asyncio keeps a task's exception
        # to itself: the server would not stop
        caught = []
        for name in ("SIGINT", "SIGTERM", "SIGHUP"):
            sig = getattr(signal, name, None)
            if sig is None:
                continue
            try:
                loop.add_signal_handler(sig, stop.set)
                caught.append(sig)
            except (NotImplementedError, RuntimeError, ValueError):  # not the main thread, or no such support
                pass
        if ready is not None:
            ready(url, server)
        try:
            await stop.wait()
        finally:
            for sig in caught:
                loop.remove_signal_handler(sig)
            await server.stop()

    asyncio.run(main())


def cmd_edit(args) -> int:
    """``bipcad edit MODEL.py``: serve the model's morph until Ctrl-C, SIGTERM or SIGHUP.

    Parameters
    ----------
    args : argparse.Namespace
        ``model`` (a ``.py`` model file), ``port`` (0..65535; 0: a free one), ``model_timeout``
        (seconds) and ``model_memory`` (MB) for the model's process.

    Returns
    -------
    int : the exit status, 0
    """
    from bipcad.cli.interrupts import Stopped

    if not args.model.endswith(".py"):
        raise InvalidParameter(f"{args.model}: bipcad edit takes a model file (a .py defining controls())")
    if not 0 <= args.port <= 65535:
        raise InvalidParameter(f"--port {args.port}: give a port number 0..65535 (0: a free one)")

    def ready(url, server):
        names = ", ".join(p["name"] for p in server.params) or "none"
        print(f"bipcad edit: {args.model} at {url} (parameters: {names}); open it in a browser, Ctrl-C stops",
              flush=True)

    try:
        serve(args.model, port=args.port, ready=ready, timeout=getattr(args, "model_timeout", DEFAULT_TIMEOUT),
              memory_mb=getattr(args, "model_memory", None))  # returns on Ctrl-C (SIGINT), SIGTERM or SIGHUP
    except (Stopped, KeyboardInterrupt):  # a signal before the server took them over
        pass
    except OSError as exc:
        raise BipcadError(f"bipcad edit: cannot listen on 127.0.0.1:{args.port} ({exc.strerror or exc}); "
                          f"pick another --port (0: a free one)") from None
    print("bipcad edit: stopped", file=sys.stderr)
    return 0
