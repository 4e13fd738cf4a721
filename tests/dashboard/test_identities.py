"""Identities cost a reader of the store nothing to learn: the store keeps a keyed hash of each
cookie (rlinf.store.identities), the secret in a 0600 file, and old raw rows are migrated. The
cookie is ``__Host-`` + Secure when the request came over HTTPS, and forwarding headers count
only from a trusted proxy (ui.origin in front of ui.identity's real route)."""

from __future__ import annotations

import asyncio
import secrets
import stat
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pytest
from starlette.applications import Starlette
from starlette.middleware import Middleware

from rlinf.core.config import TrainConfig
from rlinf.store import browsers, identities
from rlinf.store.demos import DemoStore
from rlinf.store.runstore import RunStore
from ui import identity
from ui.origin import ExactOrigin


def test_the_secret_is_private_made_once_and_kept(tmp_path: Path) -> None:
    db = tmp_path / "runs.sqlite"
    first = identities.load_secret(db)
    mode = stat.S_IMODE(identities.secret_path(db).stat().st_mode)
    assert mode == 0o600 and len(first) == 32
    assert identities.load_secret(db) == first
    assert identities.load_secret(tmp_path / "other.sqlite") != first


def test_raw_cookies_of_an_older_store_are_rewritten_keyed(tmp_path: Path) -> None:
    db = tmp_path / "runs.sqlite"
    cookie, other = secrets.token_urlsafe(24), secrets.token_urlsafe(24)
    with RunStore(db) as store:
        store.create_run("r1", TrainConfig(episodes=5).to_dict())
        browsers.claim(store, "r1", cookie)  # as versions before this one kept it
        demos = DemoStore(store)
        demos.create("CliffWalking-v1", other, demo_id="d1")
        key = identities.load_secret(db)
        assert identities.migrate(store, key) == 2
        assert identities.migrate(store, key) == 0  # once
        assert browsers.browser_of(store, "r1") == identities.keyed(key, cookie)
        assert browsers.runs_of(store, identities.keyed(key, cookie)) == ["r1"]
        assert [d.owner for d in demos.list_sets(None, everyone=True)] == [identities.keyed(key, other)]
    for path in tmp_path.glob("runs.sqlite*"):
        data = path.read_bytes()
        assert cookie.encode() not in data and other.encode() not in data, path


@dataclass
class Answer:
    status_code: int
    headers: dict[str, str]
    body: bytes


class _Client:
    """Drives the ASGI app in-process over one HTTP request, as uvicorn would (the peer is
    'testclient'; the Host header is ``host``)."""

    def __init__(self, app: Starlette, host: str) -> None:
        self.app, self.host = app, host

    def post(self, path: str, *, content: str, headers: dict[str, str]) -> Answer:
        sent: list[dict] = []
        body = [{"type": "http.request", "body": content.encode(), "more_body": False}]

        async def receive() -> dict:
            return body.pop(0) if body else {"type": "http.disconnect"}

        async def send(message: dict) -> None:
            sent.append(message)

        raw = [(b"host", self.host.encode())] + [(k.lower().encode(), v.encode()) for k, v in headers.items()]
        scope = {
            "type": "http",
            "asgi": {"version": "3.0"},
            "http_version": "1.1",
            "method": "POST",
            "scheme": "http",
            "path": path,
            "raw_path": path.encode(),
            "query_string": b"",
            "root_path": "",
            "headers": raw,
            "client": ("testclient", 50000),
            "server": ("127.0.0.1", 8501),
        }
        # a thread of its own: a browser test's Playwright may hold this thread's event loop
        with ThreadPoolExecutor(1) as pool:
            pool.submit(asyncio.run, self.app(scope, receive, send)).result()
        start = next(m for m in sent if m["type"] == "http.response.start")
        body = b"".join(m.get("body", b"") for m in sent if m["type"] == "http.response.body")
        return Answer(start["status"], {k.decode(): v.decode() for k, v in start.get("headers", [])}, body)


def _client(proxies: str = "", public: str = "", host: str = "dash.lab:8501") -> _Client:
    """ui.identity's real route behind ui.origin."""
    return _Client(
        Starlette(routes=identity.ROUTES, middleware=[Middleware(ExactOrigin, public=public, proxies=proxies)]), host
    )


def _claim() -> str:
    claim, given = secrets.token_urlsafe(24), secrets.token_urlsafe(24)
    identity._claims[claim] = (time.monotonic(), given)
    return claim


def test_over_https_through_the_trusted_proxy_the_cookie_is_host_prefixed_and_secure() -> None:
    client = _client(proxies="testclient")
    headers = {"X-Forwarded-Proto": "https", "X-Forwarded-For": "10.1.2.3", "Origin": "https://dash.lab:8501"}
    answer = client.post(identity.PATH, content=_claim(), headers=headers)
    assert answer.status_code == 204
    cookie = answer.headers["set-cookie"]
    assert cookie.startswith(f"{identity.SECURE_COOKIE}=")
    assert "Secure" in cookie and "Path=/" in cookie and "HttpOnly" in cookie and "Domain" not in cookie
    plain = client.post(identity.PATH, content=_claim(), headers={"Origin": "http://dash.lab:8501"})
    assert plain.headers["set-cookie"].startswith(f"{identity.COOKIE}=") and "Secure" not in plain.headers["set-cookie"]


@pytest.mark.parametrize(
    "proxies, headers",
    [
        ("", {"X-Forwarded-Proto": "https"}),  # no proxy configured: nobody may say so
        ("10.0.0.1", {"X-Forwarded-For": "10.1.2.3"}),  # a proxy is configured, but it is not this peer
    ],
)
def test_forwarding_headers_from_anyone_else_are_refused(proxies: str, headers: dict) -> None:
    answer = _client(proxies).post(identity.PATH, content=_claim(), headers=headers)
    assert answer.status_code == 403 and "set-cookie" not in answer.headers
    assert answer.body.startswith(b"refused: X-Forwarded-For/-Proto from a peer not named in RLINF_TRUSTED_PROXY")


def test_a_public_origin_behind_the_proxy_is_accepted_and_another_port_is_not() -> None:
    client = _client(proxies="testclient", public="https://rl.lab.example", host="127.0.0.1:8501")
    fwd = {"X-Forwarded-Proto": "https", "X-Forwarded-For": "10.1.2.3"}
    ok = client.post(identity.PATH, content=_claim(), headers={**fwd, "Origin": "https://rl.lab.example"})
    assert ok.status_code == 204
    other = client.post(identity.PATH, content=_claim(), headers={**fwd, "Origin": "https://rl.lab.example:8443"})
    assert other.status_code == 403
