"""This browser's identity: a random id in an HttpOnly, SameSite=Strict cookie, so the runs a
browser starts stay its own across reloads, pages and tabs while no URL carries a capability.

The script reads the cookies the browser sent with its session's websocket
(``st.context.cookies``). A browser without the cookie (its first visit) is given an id by that
session at once, and the page hands the browser a one-time claim (never the id itself) that it
posts to ``POST /rlinf/identity``; the route answers with the cookie, unless the browser has one
already (another tab's). Page scripts cannot read the cookie (HttpOnly) and other sites cannot
make the browser send it (SameSite=Strict); another port of the same host is same-site and does
receive it, which is why the socket and this route check the exact origin (ui.origin). Over
HTTPS (directly, or through RLINF_TRUSTED_PROXY) the cookie is ``__Host-rlinf_browser`` with
``Secure; Path=/`` and no Domain: a page served over plain HTTP (another port) can neither read
nor overwrite it. The identity the server uses and the store keeps is a keyed hash of the cookie
(rlinf.store.identities), never the cookie itself. Ceilings: at most MAX_CLAIMS claims wait, each for
at most CLAIM_TTL_S; a claim's body is read up to 64 bytes.
"""

from __future__ import annotations

import re
import secrets
import threading
import time
from collections import OrderedDict

import streamlit as st
from starlette.requests import Request
from starlette.responses import Response
from starlette.routing import Route

from rlinf.store.identities import keyed, load_secret
from ui.origin import SCHEME
from ui.paths import db_path

COOKIE = "rlinf_browser"
"""The cookie's name over plain HTTP."""
SECURE_COOKIE = "__Host-rlinf_browser"
"""Its name over HTTPS: Secure, Path=/, no Domain (the strictest form browsers have)."""
PATH = "/rlinf/identity"
MAX_AGE_S = 180 * 24 * 3600
"""The cookie lasts half a year (a browser that clears it starts afresh; its runs stay in the library)."""
MAX_CLAIMS = 10_000
CLAIM_TTL_S = 600.0
_GIVEN, _CLAIM = "_browser_given", "_browser_claim"
_ID = re.compile(r"[A-Za-z0-9_-]{32}")

_lock = threading.Lock()
_claims: OrderedDict[str, tuple[float, str]] = OrderedDict()


def _valid(value: object) -> bool:
    return isinstance(value, str) and _ID.fullmatch(value) is not None


def cookie_name(scheme: str | None) -> str:
    """The cookie a request over ``scheme`` (ui.origin's decision) carries."""
    return SECURE_COOKIE if scheme == "https" else COOKIE


def _cookie() -> str | None:
    """This session's cookie value, read under the name its scheme uses."""
    return st.context.cookies.get(cookie_name(st.context.headers.get(SCHEME)))


@st.cache_resource
def _secret(path: str) -> bytes:
    try:
        return load_secret(path)
    except OSError:  # no writable place beside the store: identities last as long as the process
        return secrets.token_bytes(32)


def secret() -> bytes:
    """The key of the identities' hash, kept in a 0600 file beside the run store."""
    return _secret(db_path())


def browser_id() -> str | None:
    """The identity of the browser this session runs in: the keyed hash of its cookie, else of
    the id this session gave it (its first visit, the cookie on its way); None outside a script
    run. Never the cookie itself: this is what the manager and the store hold."""
    cookie = _cookie()
    raw = cookie if _valid(cookie) else st.session_state.get(_GIVEN)
    return None if raw is None else keyed(secret(), raw)


def ensure() -> None:
    """Give a browser without the cookie an id (every page calls this first, ui.menu.page)."""
    if _valid(_cookie()):
        return
    if _GIVEN not in st.session_state:
        given, claim = secrets.token_urlsafe(24), secrets.token_urlsafe(24)
        with _lock:
            _claims[claim] = (time.monotonic(), given)
            _expire()
        st.session_state[_GIVEN], st.session_state[_CLAIM] = given, claim
    claim = st.session_state[_CLAIM]  # a token of letters, digits, - and _: nothing to escape
    script = f"<script>fetch('{PATH}', {{method: 'POST', body: '{claim}', credentials: 'same-origin'}})</script>"
    st.sidebar.html(script, unsafe_allow_javascript=True)


def _expire() -> None:
    """Drop claims older than CLAIM_TTL_S and the oldest beyond MAX_CLAIMS (lock held)."""
    now = time.monotonic()
    while _claims and now - next(iter(_claims.values()))[0] > CLAIM_TTL_S:
        _claims.popitem(last=False)
    while len(_claims) > MAX_CLAIMS:
        _claims.popitem(last=False)


def _take(claim: str) -> str | None:
    with _lock:
        _expire()
        entry = _claims.pop(claim, None)
    return entry[1] if entry else None


async def endpoint(request: Request) -> Response:
    body = b""
    async for chunk in request.stream():
        body += chunk
        if len(body) > 64:
            return Response(status_code=413)
    given = _take(body.decode("ascii", errors="replace"))
    if given is None:
        return Response(status_code=404)
    response = Response(status_code=204, headers={"Cache-Control": "no-store"})
    https = request.headers.get(SCHEME) == "https"
    name = cookie_name("https" if https else "http")
    if not _valid(request.cookies.get(name)):  # never replace a cookie the browser has
        response.set_cookie(name, given, max_age=MAX_AGE_S, path="/", secure=https, httponly=True, samesite="strict")
    return response


ROUTES = [Route(PATH, endpoint, methods=["POST"])]
