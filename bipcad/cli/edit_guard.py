"""Which requests ``bipcad edit`` answers, and the cookie that keeps its token out of URLs.

Every request must name the server in its Host header (a DNS-rebinding page names its
own), come from the server's own page when it says where it comes from (the Origin
header: another site's page opening the WebSocket says so) and carry the run's random
token, compared in constant time (:func:`secrets.compare_digest`).

The token travels in a URL once: the one ``bipcad edit`` prints (``/?token=...``). The
server answers it with a redirect (303) to ``/`` that sets the token as a cookie
(``HttpOnly``: no script reads it; ``SameSite=Strict``: no other site's page sends it;
no ``Secure``: the server is http on localhost) and is not cached, so the address bar,
the browser's history and a copied link hold no token. The page's fetches and its
WebSocket then carry the cookie alone. ``?token=`` keeps working on every route, for
scripts. Cookies are not kept apart by port: the cookie's name holds the port, so two
servers on this machine do not overwrite each other's.
"""
from __future__ import annotations

import secrets

__all__ = ["LOOPBACK", "cookie_name", "refusal", "welcome"]

LOOPBACK = ("127.0.0.1", "localhost", "[::1]")  # the names of this machine a browser may use for the server


def cookie_name(port: int) -> str:
    """The name of the token's cookie of the server on ``port``."""
    return f"bipcad-edit-{port}"


def _addresses(port: int) -> tuple[set, set]:
    """The Host headers and the origins that name the server on ``port``."""
    hosts = {f"{name}:{port}" for name in LOOPBACK}
    if port == 80:  # the default port: a browser leaves it out
        hosts |= set(LOOPBACK)
    return hosts, {f"http://{h}" for h in hosts}


def _is(given: str, token: str) -> bool:
    return bool(given) and secrets.compare_digest(given.encode("utf-8"), token.encode("utf-8"))


def _cookie(request, port: int) -> str:
    """The token's cookie of ``request`` ("" without one, or where its Cookie header does not parse)."""
    try:
        return request.cookies.get(cookie_name(port), "")
    except (ValueError, KeyError):  # http.cookies.CookieError is a KeyError
        return ""


def refusal(request, host: str, port: int, token: str) -> str | None:
    """Why ``request`` is refused (one line), or None: it names the server ``host:port``
    (Host), comes from its page if it says where it comes from (Origin) and carries
    ``token`` in its token cookie or its ``?token=``."""
    hosts, origins = _addresses(port)
    own = f"http://{host}:{port}"
    named = request.headers.get("Host", "")
    if named.lower() not in hosts:
        return f"the Host {named!r} is not this server ({host}:{port}); open the URL bipcad edit printed"
    origin = request.headers.get("Origin")
    if origin is not None and origin.lower() not in origins:
        return f"a page of {origin!r} may not use this server; only its own page ({own}/) may"
    given = [request.query.get("token", ""), _cookie(request, port)]
    if any(_is(g, token) for g in given):
        return None
    return (f"{'a wrong' if any(given) else 'no'} token; open the URL bipcad edit printed "
            f"({own}/?token=...)")


def welcome(request, port: int, token: str):
    """The answer to ``/?token=...`` (a request :func:`refusal` let through): a 303 to ``/``
    that sets the token's cookie (only a right token becomes the cookie), not cached;
    None where the URL has no token."""
    from aiohttp import web

    if "token" not in request.query:
        return None
    headers = {"Location": "/", "Cache-Control": "no-store", "Referrer-Policy": "no-referrer"}
    if _is(request.query["token"], token):
        headers["Set-Cookie"] = f"{cookie_name(port)}={token}; HttpOnly; SameSite=Strict; Path=/"
    return web.Response(status=303, headers=headers, text="bipcad edit: the page is at /\n", content_type="text/plain")
