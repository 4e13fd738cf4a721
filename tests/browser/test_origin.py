"""Another port of the same host is another origin: the dashboard's socket and its state-changing
routes refuse it (ui.origin), while the dashboard's own page works as before.

127.0.0.1:<dashboard> and 127.0.0.1:<other> are one site to the browser (cookies are scoped by
host, not port), so loopback is all these tests need."""

from __future__ import annotations

import http.server
import threading
import urllib.error
import urllib.request
from collections.abc import Iterator

import pytest
from playwright.sync_api import Page
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from harness.server import Server, free_port
from ui.identity import PATH


@pytest.fixture(scope="module")
def dash(tmp_path_factory) -> Iterator[Server]:
    srv = Server(tmp_path_factory.mktemp("origin") / "runs.sqlite").start()
    yield srv
    srv.stop()


def _socket_status(srv: Server, origin: str | None, headers: dict | None = None) -> int:
    """The HTTP status of a websocket handshake to the dashboard (101 when it opens)."""
    url = f"ws://127.0.0.1:{srv.port}/_stcore/stream"
    try:
        with connect(url, origin=origin, additional_headers=headers, open_timeout=10):
            return 101
    except InvalidStatus as exc:
        return exc.response.status_code


def _post_status(srv: Server, origin: str | None, headers: dict | None = None) -> int:
    request = urllib.request.Request(f"{srv.url}{PATH}", data=b"x" * 32, method="POST", headers=headers or {})
    if origin is not None:
        request.add_header("Origin", origin)
    try:
        with urllib.request.urlopen(request, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_another_port_is_refused_on_the_socket_and_the_identity_route(dash: Server) -> None:
    other = f"http://127.0.0.1:{dash.port + 1 if dash.port < 65535 else dash.port - 1}"
    assert _socket_status(dash, other) == 403
    assert _post_status(dash, other) == 403
    assert _socket_status(dash, "null") == 403
    assert _socket_status(dash, f"https://127.0.0.1:{dash.port}") == 403  # another scheme
    # its own origin (as the browser writes it, and spelled with localhost's other name refused)
    assert _socket_status(dash, dash.url) == 101
    assert _post_status(dash, dash.url) == 404  # passed the check; an unknown claim
    assert _socket_status(dash, f"http://localhost:{dash.port}") == 403


def test_forwarding_headers_are_refused_without_a_trusted_proxy(dash: Server) -> None:
    """uvicorn believes X-Forwarded-For from any loopback client: without RLINF_TRUSTED_PROXY,
    a classmate on the host could pick any address (and so any share) that way."""
    assert _socket_status(dash, dash.url, {"X-Forwarded-For": "10.9.8.7"}) == 403
    assert _post_status(dash, dash.url, {"X-Forwarded-Proto": "https"}) == 403


def _serve_other_port(html: str) -> tuple[http.server.HTTPServer, str]:
    """A classmate's page on another loopback port (a plain http.server in a thread)."""
    body = html.encode()

    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/html")
            self.send_header("Content-Length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args) -> None:
            pass

    port = free_port()
    server = http.server.HTTPServer(("127.0.0.1", port), Handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{port}/"


PROBE = """<script>
window.result = new Promise(done => {
  const ws = new WebSocket('ws://127.0.0.1:%d/_stcore/stream');
  ws.onopen = () => { ws.close(); done('open'); };
  ws.onerror = () => done('refused');
});
</script>"""


def test_a_page_on_another_port_cannot_open_the_socket_in_chromium(dash: Server, page: Page) -> None:
    with page.expect_response(lambda r: r.url.endswith(PATH)) as claimed:
        page.goto(dash.url)
    assert claimed.value.status == 204
    assert any(c["name"] == "rlinf_browser" for c in page.context.cookies())  # the claim's POST passed
    own = page.evaluate(
        "() => new Promise(done => { const ws = new WebSocket(location.origin.replace('http', 'ws')"
        " + '/_stcore/stream'); ws.onopen = () => { ws.close(); done('open'); };"
        " ws.onerror = () => done('refused'); })"
    )
    assert own == "open"
    other, url = _serve_other_port(PROBE % dash.port)
    try:
        page.goto(url)
        assert page.evaluate("() => window.result") == "refused"
    finally:
        other.shutdown()
        other.server_close()
