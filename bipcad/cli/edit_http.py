"""The HTTP layer of ``bipcad edit`` below its routes: what aiohttp itself answers and logs.

A request aiohttp cannot read (a malformed request line, a header past its limits) gets
its 4xx with one line of text, and the terminal one ``bipcad edit:`` line, never a
traceback; the server stops within half a second, whatever its requests wait on.
"""
from __future__ import annotations

import html
import logging
import os
import sys

__all__ = ["one_line_runner", "waiting_page", "WAITING_HEADERS"]

# the waiting page: not ready yet (try again in 2 s), no Referer, no framing, no scripts
WAITING_HEADERS = {"Retry-After": "2", "Referrer-Policy": "no-referrer", "X-Frame-Options": "DENY",
                   "Content-Security-Policy": "default-src 'none'"}


def _line(text: str, most: int = 200) -> str:
    return " ".join(str(text).split())[:most]


class _OneLine(logging.Handler):
    """aiohttp's server log as ``bipcad edit`` lines: one line per record, no traceback."""

    def emit(self, record) -> None:
        exc = record.exc_info[1] if record.exc_info else None
        why = "" if exc is None else f": {type(exc).__name__}" + (f": {_line(exc, 300)}" if str(exc) else "")
        print(f"bipcad edit: {_line(record.getMessage())}{why}", file=sys.stderr, flush=True)


def _http_log() -> logging.Logger:
    log = logging.getLogger("bipcad.edit.http")
    if not log.handlers:
        log.addHandler(_OneLine())
        log.propagate = False
    return log


def _classes():
    """The aiohttp server and request handler whose error answers are one line."""
    from aiohttp import web
    from aiohttp.web_protocol import RequestHandler

    class Handler(RequestHandler):
        def handle_error(self, request, status=500, exc=None, message=None):
            if status != 500:  # aiohttp's own message spans lines (the bad bytes, a caret under them)
                message = f"bipcad edit: bad request: {_line(message or exc or status)}\n"
            return super().handle_error(request, status, exc, message)

    class Server(web.Server):
        def __call__(self):
            return Handler(self, loop=self._loop, **self._kwargs)

    return Server


def one_line_runner(app):
    """An ``aiohttp.web.AppRunner`` of ``app`` whose log lines and error answers are one line each.

    Parameters
    ----------
    app : aiohttp.web.Application

    Returns
    -------
    aiohttp.web.AppRunner : not set up yet
    """
    from aiohttp import web

    server_class = _classes()

    class Runner(web.AppRunner):
        async def _make_server(self):
            server = await super()._make_server()
            server.__class__ = server_class  # the same server, making one-line request handlers
            return server

    return Runner(app, access_log=None, shutdown_timeout=0.5, logger=_http_log())


def waiting_page(path: str, error) -> str:
    """The page ``/`` answers while the model has not built yet: what is wrong (escaped),
    and a reload every 2 s (the server rebuilds when the file changes) until it builds."""
    name = html.escape(os.path.basename(path))
    why = html.escape(str(error)) if error else "it is building"
    return (f"<!doctype html><meta charset=utf-8><meta http-equiv=refresh content=2>"
            f"<title>{name}: not built yet</title><body>"
            f"<h1>{name} does not build yet</h1><pre>{why}</pre>"
            f"<p>Fix the model file and save it: this page reloads every 2 seconds until it builds.</p>")
