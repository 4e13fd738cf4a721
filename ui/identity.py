"""This browser's identity: a random id in an HttpOnly, SameSite=Strict cookie, so the runs a
browser starts stay its own across reloads, pages and tabs while no URL carries a capability.

The script reads the cookies the browser sent with its session's websocket
(``st.context.cookies``). A browser without the cookie (its first visit) is given an id by that
session at once, and the page hands the browser a one-time claim (never the id itself) that it
posts to ``POST /rlinf/identity``; the route answers with the cookie, unless the browser has one
already (another tab's). Page scripts cannot read the cookie (HttpOnly) and other sites cannot
make the browser send it (SameSite=Strict). Ceilings: at most MAX_CLAIMS claims wait, each for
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

COOKIE = "rlinf_browser"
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


def browser_id() -> str | None:
    """The id of the browser this session runs in: its cookie, else the id this session gave it
    (its first visit, the cookie on its way); None outside a script run."""
    cookie = st.context.cookies.get(COOKIE)
    return cookie if _valid(cookie) else st.session_state.get(_GIVEN)


def ensure() -> None:
    """Give a browser without the cookie an id (every page calls this first, ui.menu.page)."""
    if _valid(st.context.cookies.get(COOKIE)):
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
    if not _valid(request.cookies.get(COOKIE)):  # never replace a cookie the browser has
        response.set_cookie(COOKIE, given, max_age=MAX_AGE_S, path="/", httponly=True, samesite="strict")
    return response


ROUTES = [Route(PATH, endpoint, methods=["POST"])]
