"""An exact-origin check on the websocket and on every state-changing request, and the client's
address and scheme decided once, by rules the operator sets.

Browsers scope cookies by host, not port: a classmate's page on another port of the lab server
receives this dashboard's cookie and is "same-site", and Streamlit's own websocket check
compares host names only. So a request that carries an ``Origin`` must carry exactly this
dashboard's (scheme, host and port, as the browser addressed it), or one of
``RLINF_PUBLIC_ORIGIN`` behind a proxy; anything else gets 403. A request without ``Origin`` is
not a browser's page script (browsers send it on every websocket and every POST) and carries no
victim's cookie: it passes, as Streamlit lets it.

Forwarding headers (X-Forwarded-For, X-Forwarded-Proto) are believed only from a proxy named in
``RLINF_TRUSTED_PROXY``; without one, a request carrying them is refused (uvicorn would believe
them from any loopback client and let a classmate on the host pick their address). The decision
travels to the page in two headers set here (any copy the client sent is dropped): ``CLIENT``
and ``SCHEME``, which the page reads from ``st.context.headers``.
"""

from __future__ import annotations

import logging
import os
from urllib.parse import urlsplit

from starlette.types import ASGIApp, Receive, Scope, Send

CLIENT = "x-rlinf-client"
"""The client's address as decided here (loopback addresses as 127.0.0.1)."""
SCHEME = "x-rlinf-scheme"
"""``https`` when the browser reached the dashboard over TLS (directly or through the proxy)."""
SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_FORWARDED = (b"x-forwarded-for", b"x-forwarded-proto")
_DEFAULT_PORTS = {"http": 80, "https": 443}
_LOOPBACK = {"127.0.0.1", "::1", "localhost"}
UNTRUSTED_PROXY = (
    "refused: X-Forwarded-For/-Proto from a peer not named in RLINF_TRUSTED_PROXY "
    "(behind a proxy, set RLINF_TRUSTED_PROXY to its address)"
)
_log = logging.getLogger("rlinf.origin")


def _split(value: str) -> tuple[str, ...]:
    return tuple(p.strip() for p in value.split(",") if p.strip())


def normal_origin(url: str) -> str | None:
    """``scheme://host:port`` in lower case with the port always given; None if not an origin."""
    try:
        parts = urlsplit(url.strip())
        port = parts.port
    except ValueError:
        return None
    if parts.scheme not in _DEFAULT_PORTS or not parts.hostname:
        return None
    return f"{parts.scheme}://{parts.hostname.lower()}:{port or _DEFAULT_PORTS[parts.scheme]}"


class ExactOrigin:
    """ASGI middleware (an ``st.App`` ``middleware`` entry): refuses a cross-origin websocket or
    state-changing request with 403 and stamps the client's address and scheme on the rest."""

    def __init__(self, app: ASGIApp, public: str | None = None, proxies: str | None = None) -> None:
        self.app = app
        public = os.environ.get("RLINF_PUBLIC_ORIGIN", "") if public is None else public
        self.public = {o for o in map(normal_origin, _split(public)) if o}
        """Origins accepted besides the dashboard's own (RLINF_PUBLIC_ORIGIN, comma-separated)."""
        proxies = os.environ.get("RLINF_TRUSTED_PROXY", "") if proxies is None else proxies
        self.proxies = set(_split(proxies))
        """Addresses whose forwarding headers are believed (RLINF_TRUSTED_PROXY, comma-separated)."""
        self.warned = False

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        headers = [(k, v) for k, v in scope["headers"] if k not in (CLIENT.encode(), SCHEME.encode())]
        found = dict(headers)
        decided = self._decide(scope, found)
        if decided is None:
            if not self.warned:  # once: the operator reads why every page is refused, a flood fills no log
                self.warned = True
                _log.warning(UNTRUSTED_PROXY)
            await _refuse(scope, receive, send, UNTRUSTED_PROXY)
            return
        if not self._origin_ok(scope, found, decided[1]):
            await _refuse(scope, receive, send, "cross-origin request refused")
            return
        client, scheme = decided
        headers += [(CLIENT.encode(), client.encode()), (SCHEME.encode(), scheme.encode())]
        await self.app({**scope, "headers": headers}, receive, send)

    def _decide(self, scope: Scope, headers: dict[bytes, bytes]) -> tuple[str, str] | None:
        """(client address, http or https), or None for forwarding headers nobody vouches for."""
        peer = (scope.get("client") or ("", 0))[0]
        scheme = "https" if scope.get("scheme") in ("https", "wss") else "http"
        forwarded = [headers[h].decode("latin-1") for h in _FORWARDED if h in headers]
        if forwarded:
            if not self.proxies:
                return None
            chain = _split(headers.get(b"x-forwarded-for", b"").decode("latin-1"))
            if peer in self.proxies:  # uvicorn did not believe them: we do
                peer = chain[-1] if chain else peer
                proto = headers.get(b"x-forwarded-proto", b"").decode("latin-1").strip().lower()
                scheme = "https" if proto == "https" else scheme
            elif not (chain and chain[-1] == peer and self.proxies & _LOOPBACK):
                return None  # neither our proxy nor uvicorn's rewrite of a loopback one
        return ("127.0.0.1" if peer in _LOOPBACK else peer or "unknown"), scheme

    def _origin_ok(self, scope: Scope, headers: dict[bytes, bytes], scheme: str) -> bool:
        if scope["type"] == "http" and scope["method"] in SAFE_METHODS:
            return True
        origin = headers.get(b"origin")
        if origin is None:
            return True
        got = normal_origin(origin.decode("latin-1"))
        host = headers.get(b"host", b"").decode("latin-1")
        own = normal_origin(f"{scheme}://{host}") if host else None
        return got is not None and (got == own or got in self.public)


async def _refuse(scope: Scope, receive: Receive, send: Send, why: str) -> None:
    """403 (saying ``why``) before anything else runs: a websocket is refused during its handshake."""
    if scope["type"] == "websocket":
        await receive()  # websocket.connect
        await send({"type": "websocket.close", "code": 1008})  # before accept: the server answers 403
        return
    body = f"{why}\n".encode()
    start = {"type": "http.response.start", "status": 403, "headers": [(b"content-length", str(len(body)).encode())]}
    await send(start)
    await send({"type": "http.response.body", "body": body})
