"""The Train page's live view, served on its own channel: the run lines and curves each second
without a Streamlit rerun.

A Streamlit rerun, even of a fragment holding one progress bar, costs the browser most of the
50 ms a tick may take on this page (React re-renders the page's element tree;
``python -m bench.chromium_floor`` prints the figure), so a page refreshed by reruns cannot stay
under 50 ms a tick. Instead the page's script publishes, at each
of its runs, what the session's live view shows (its runs, their names and colours, the curve
options) under the session's feed token; the live-figures frame then asks ``GET /rlinf/feed``
(the token in the ``X-Rlinf-Feed`` header)
for the view as it is now, at the interval each answer names, and draws it in place. Streamlit
reruns the live fragment only when something its elements show changes (a run's status: the
buttons follow it; the frame asks for that rerun) and on a slow timer.

The token is a random capability of one session: the feed shows only the runs that session
lists, read-only. Ceilings: at most ``MAX_FEEDS`` sessions are published (least recently used
dropped first), each lists at most ``ui.state.MAX_SESSION_RUNS`` runs, a feed nobody reads or
publishes for ``FEED_TTL_S`` is dropped, and a feed builds one answer at a time and at most one
per ``MIN_INTERVAL_S`` (a client asking faster gets the last one again).
"""

from __future__ import annotations

import json
import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field

from starlette.concurrency import run_in_threadpool
from starlette.requests import Request
from starlette.responses import JSONResponse, Response
from starlette.routing import Route

from rlinf.core.labels import distinct
from rlinf.live import ACTIVE, RunManager, Snapshot
from rlinf.viz import figures

PATH = "/rlinf/feed"
TOKEN_HEADER = "X-Rlinf-Feed"
"""The token travels in this request header, never in the URL (which servers log and users copy)."""
MAX_FEEDS = 1000
FEED_TTL_S = 600.0
MIN_INTERVAL_S = 0.25
"""A feed builds at most one answer per this many seconds, however fast a client asks."""


@dataclass
class Feed:
    """What one session's live view shows, as its last script run published it."""

    run_ids: list[str]
    manager: RunManager
    """Where the runs are looked up at each answer: a run the server forgot is not kept alive
    by a feed (a closed tab's feed lives on until FEED_TTL_S)."""
    palette: dict[str, str]
    opts: figures.CurveOptions
    every: Callable[[bool], float | None]
    """The polling interval, given whether any of its runs trains (None: stop polling)."""
    seen: float = field(default_factory=time.monotonic)
    lock: threading.Lock = field(default_factory=threading.Lock)
    last: tuple[float, str] | None = None
    """When the last answer was built, and its text (served again to a client that asks sooner
    than MIN_INTERVAL_S after it)."""


_lock = threading.Lock()
_feeds: OrderedDict[str, Feed] = OrderedDict()


def new_token() -> str:
    return secrets.token_urlsafe(16)


def publish(token: str, feed: Feed) -> None:
    """Make ``feed`` what ``token`` serves (a script run of the session that holds the token)."""
    with _lock:
        _feeds[token] = feed
        _feeds.move_to_end(token)
        _expire()


def withdraw(token: str) -> None:
    """Stop serving ``token`` (its session lists no runs now)."""
    with _lock:
        _feeds.pop(token, None)


def _expire() -> None:
    """Drop feeds unread for FEED_TTL_S and the least recently used beyond MAX_FEEDS (lock held;
    the least recently used are first, so the scan stops at the first fresh one)."""
    now = time.monotonic()
    while _feeds and now - next(iter(_feeds.values())).seen > FEED_TTL_S:
        _feeds.popitem(last=False)
    while len(_feeds) > MAX_FEEDS:
        _feeds.popitem(last=False)


def labelled(snaps: list[Snapshot]) -> dict[str, str]:
    """Each run's label as it is now, made distinct where two runs would share one (the page and
    the feed name runs alike)."""
    return dict(zip([s.run_id for s in snaps], distinct([s.label for s in snaps], [s.run_id for s in snaps])))


def view(snaps: list[Snapshot], feed: Feed) -> dict:
    """The live view of ``snaps``: one line per run and the three curve charts (as JSON text).
    Names are the runs' labels now (a tweak or a rename changes them between page runs)."""
    names = labelled(snaps)
    return {
        "every": feed.every(any(s.status in ACTIVE for s in snaps)),
        "runs": [run_line(s, names[s.run_id], feed.palette[s.run_id]) for s in snaps],
        "figures": curve_charts(snaps, names, feed.palette, feed.opts),
    }


def run_line(s: Snapshot, name: str, color: str) -> dict:
    """How far a run is and how it is going: what the page's live line says, as data (the frame
    shows every text with textContent: a label is never markup)."""
    status = "stopping" if s.stopping else s.status  # answered at once, ended within ~1,000 steps
    # the kernel's own speed (agent steps over all seeds per second of computing), not the
    # run's pace: a throttled run waits between chunks
    if s.steps_per_s is not None:
        rate = f"kernel {s.steps_per_s / 1e6:.2f} M steps/s"
    else:  # a run that ended before a second chunk was timed will never be measured
        rate = "measuring speed…" if s.status in ACTIVE else "speed not measured"
    values = f"ε {s.hyper.epsilon(s.episodes_done):.3f} · α {s.hyper.alpha:g}"
    if s.config.uses_beta:
        values += f" · β {s.hyper.beta:g}"
    return {
        "id": s.run_id,
        "name": name,
        "color": color,
        "status": s.status,
        "fraction": min(1.0, s.episodes_done / s.config.episodes),
        "progress": f"{status} · episode {s.episodes_done}/{s.config.episodes}",
        "detail": f"{rate} · {values}",
    }


def curve_charts(snaps: list[Snapshot], names: dict[str, str], palette: dict[str, str], opts) -> list[str]:
    """The return chart, and episode length and policy entropy beside each other, as JSON text
    for the frame's canvas charts."""
    sources = [  # keyed by run: each tick smooths only the episodes new since the last one
        figures.CurveSource(names[s.run_id], s.history, palette[s.run_id], s.events, key=s.run_id) for s in snaps
    ]
    charts = [{**figures.streaming_spec(sources, opts, title="Return per episode"), "width": "100%"}]
    charts[0]["name"] = "Return curve"  # each chart's accessible name
    for metric, name in (("length", "Episode length curve"), ("entropy", "Policy entropy curve")):
        side = figures.CurveOptions(**{**opts.__dict__, "metric": metric, "y_scale": "linear"})
        charts.append({**figures.streaming_spec(sources, side), "width": "50%", "name": name})
    return [json.dumps(c, separators=(",", ":"), allow_nan=False) for c in charts]


def as_json(view_: dict) -> str:
    """``view_`` as JSON text; its figures are JSON already and are spliced in, not re-encoded."""
    head = json.dumps({k: v for k, v in view_.items() if k != "figures"}, separators=(",", ":"))
    return head[:-1] + ',"figures":[' + ",".join(view_["figures"]) + "]}"


def answer(token: str) -> str | None:
    """The live view ``token`` serves now, as JSON text; None for a token no session holds."""
    with _lock:
        _expire()
        feed = _feeds.get(token)
        if feed is None:
            return None
        feed.seen = time.monotonic()
        _feeds.move_to_end(token)
    with feed.lock:  # one answer at a time per session: a frame that polls faster waits its turn
        now = time.monotonic()
        if feed.last is not None and now - feed.last[0] < MIN_INTERVAL_S:
            return feed.last[1]
        lives = [live for live in map(feed.manager.get, feed.run_ids) if live is not None]
        body = as_json(view([live.snapshot() for live in lives], feed))
        feed.last = (now, body)
        return body


async def endpoint(request: Request) -> Response:
    token = request.headers.get(TOKEN_HEADER, "")
    body = await run_in_threadpool(answer, token) if len(token) < 64 else None
    if body is None:
        return JSONResponse({"error": "no live view under this token (reload the page)"}, status_code=404)
    return Response(body, media_type="application/json", headers={"Cache-Control": "no-store"})


ROUTES = [Route(PATH, endpoint, methods=["GET"])]
