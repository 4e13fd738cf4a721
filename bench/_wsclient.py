"""A browserless Streamlit session: speaks the app's websocket protocol (protobuf BackMsg and
ForwardMsg on /_stcore/stream) the way the frontend does, and draws nothing.

It runs the Train page, sets widgets by their key, presses buttons, keeps the URL's query
string (?run=...) the server sets, and, like the frontend's setInterval, asks for a
rerun of every ``run_every`` fragment at its interval (the run table's slow status timer, the
pictures). The run lines and curves are the live-figures frame's (ui/live_figures_assets): each
script run hands it the live feed's address, token and interval (its ``feed`` arg), and the frame
then polls ``GET /rlinf/feed`` (token in its header) itself, at the interval each answer names, and sends a
component value (a rerun of its fragment) when an answer's run statuses differ from the last
args'. This client does the same over HTTP. Each change of the displayed episode counters (the
run lines' progress texts, from an answer or from new args) is timestamped on arrival, and so is
each change of the return chart's last plotted point, so the refresh latency measured here is
the server's alone (no rendering).
"""

from __future__ import annotations

import asyncio
import base64
import json
import re
import secrets
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import websockets
from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg
from streamlit.proto.WidgetStates_pb2 import WidgetState

from ui.identity import COOKIE

EPISODE_RE = re.compile(r"(running|paused|done|stopped|error) · episode (\d+)/(\d+)")
RETRY_S = 5.0  # the frame's retry after a failed poll
TRANSIENT_404_S = 10.0  # a 404 this soon after the frame got its token, before any answer, is not counted
_TYPED = {"f8": "<f8", "f4": "<f4", "i4": "<i4"}  # plotly.js typed arrays as ui.live_figures writes them
_http = ThreadPoolExecutor(max_workers=64, thread_name_prefix="bench-feed")  # the feed's GETs (urllib blocks)


def _get(url: str, token: str, timeout: float = 30) -> tuple[int, dict | None, str]:
    """GET ``url`` with the feed's ``token``: (HTTP status, its JSON body or None, the reason if it
    failed); 0 for no answer."""
    try:
        request = urllib.request.Request(url, headers={"X-Rlinf-Feed": token})
        with urllib.request.urlopen(request, timeout=timeout) as resp:
            return resp.status, json.loads(resp.read()), ""
    except urllib.error.HTTPError as exc:
        return exc.code, None, f"HTTP {exc.code}"
    except (OSError, ValueError) as exc:
        return 0, None, f"{type(exc).__name__}: {exc}"


def _last_x(xs) -> str:
    """The last value of a trace's x, as plotly.js would read it (a plain list or a typed array)."""
    if isinstance(xs, dict) and "bdata" in xs:
        values = np.frombuffer(base64.b64decode(xs["bdata"]), dtype=_TYPED[xs["dtype"]])
        return str(values[-1].item()) if values.size else ""
    return str(xs[-1]) if isinstance(xs, list) and xs else ""


def chart_points(figures: list[dict]) -> str:
    """The return chart's (the first figure's) last plotted x per line, as the browser recorder
    reads it (bench/_harness.py): a Plotly figure's traces, or a canvas chart's runs (``kind``
    "stream": one shared x, each run's mean with None where it has no point)."""
    if not figures:
        return ""
    fig = figures[0]
    try:
        if fig.get("kind") == "stream":
            x = fig.get("x") or []
            drawn = [[i for i, y in enumerate(s["mean"]) if y is not None] for s in fig["series"]]
            return ",".join(str(x[i[-1]]) if i else "" for i in drawn)
        return ",".join(_last_x(trace.get("x")) for trace in fig.get("data", []))
    except (KeyError, IndexError, TypeError, ValueError) as exc:  # a chart format this client does not know
        return f"unreadable chart: {type(exc).__name__}"


class ProtoSession:
    """One Streamlit session over one websocket; use from one asyncio loop."""

    def __init__(self, url: str, query: str = "") -> None:
        self.server = url.rstrip("/")
        self.ws_url = self.server.replace("http://", "ws://") + "/_stcore/stream"
        self.query = query
        self.browser_id = secrets.token_urlsafe(24)
        """The identity this client's cookie carries: its runs are that browser's (ui.identity)."""
        self.page_hash = ""
        self.widgets: dict[str, str] = {}  # user key -> widget id (the id ends in "-<key>")
        self.values: dict[str, WidgetState] = {}  # widget id -> state sent with every rerun
        self.fragments: dict[str, asyncio.Task] = {}  # the frontend's setInterval timers
        self.intervals: dict[str, float] = {}
        self.runs: list[dict] = []  # the run lines shown: the last args' or the last feed answer's
        self.changes: list[float] = []  # epoch ms of each change of the displayed counters
        self.chart: list[float] = []  # epoch ms of each change of the return chart's last points
        self.polls = 0  # feed answers received
        self.reruns_asked = 0  # status changes the frame asked a rerun for
        self.errors: list[str] = []
        self.finished = asyncio.Event()
        self.updated = asyncio.Event()  # set on every message received and every feed answer
        self.titles: set[str] = set()  # "title" texts seen (st.title: the page that ran)
        # the live-figures frame (key "curves") and its feed, as the last Streamlit args named it
        self.feed: dict | None = None
        self.feed_widget, self.feed_fragment = "", ""
        self._feed_args = ""  # the feed text of the last render (the same again: ignored, as the frame)
        self._feed_since = 0.0  # monotonic time the frame got its current token
        self._feed_answered = False  # a 200 came for the current token
        self._shown_statuses: list[tuple[str, str]] = []
        self._asked_rerun = False
        self._shown_progress: list[str] = []
        self._shown_points = ""
        self._timer: asyncio.TimerHandle | None = None
        self._polling: set[asyncio.Task] = set()
        self._fragment_run: list[str] | None = None  # the running script's fragment ids ([] a full run)
        self._feed_drawn = False  # the frame got args in the running script run
        self._closed = False
        self._ws = None
        self._reader: asyncio.Task | None = None

    async def open(self) -> None:
        self._ws = await websockets.connect(
            self.ws_url,
            subprotocols=["streamlit"],
            max_size=None,
            additional_headers={"Cookie": f"{COOKIE}={self.browser_id}"},  # as a browser that has been here
        )
        self._reader = asyncio.create_task(self._read())
        await self.rerun()
        await self.wait_finished()

    async def close(self) -> None:
        self._closed = True
        self._schedule(None)
        for task in [*self.fragments.values(), *self._polling]:
            task.cancel()
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()

    # -- what a user does --
    def set_text(self, key: str, value: str) -> None:
        """A text_input (the form's Seeds and Episodes: typed text, checked by the page)."""
        wid = self.widgets[key]
        self.values[wid] = WidgetState(id=wid, string_value=str(value))

    def set_options(self, key: str, values: list[str]) -> None:
        """A select_slider or multiselect, by its options' text (sent as strings in 1.68)."""
        wid = self.widgets[key]
        state = WidgetState(id=wid)
        state.string_array_value.data.extend(values)
        self.values[wid] = state

    async def press(self, key: str) -> None:
        """Click a button (its trigger rides on one rerun); does not wait for the run to end."""
        wid = self.widgets[key]
        await self.rerun(extra=[WidgetState(id=wid, trigger_value=True)])

    async def press_timed(self, key: str, done) -> float:
        """Click the button ``key`` and return the seconds until ``done(self)`` holds for what
        the server sent since (checked on each message); inf after 30 s."""
        t0, deadline = time.perf_counter(), time.monotonic() + 30
        await self.press(key)
        while not done(self):
            if time.monotonic() > deadline:
                return float("inf")
            self.updated.clear()
            try:
                await asyncio.wait_for(self.updated.wait(), 1.0)
            except TimeoutError:
                pass
        return time.perf_counter() - t0

    async def wait_runs(self, count: int, timeout: float = 120) -> list[str]:
        """Wait until the URL lists ``count`` run ids (the page sets ?run= as it starts them)."""
        deadline = time.monotonic() + timeout
        while len(self.run_ids()) < count and time.monotonic() < deadline:
            await asyncio.sleep(0.2)
        return self.run_ids()

    def run_ids(self) -> list[str]:
        return re.findall(r"(?:^|&)run=([^&]+)", self.query)

    def counters(self) -> list[tuple[str, int, int]]:
        """(status, episodes done, episodes planned) of every run line shown."""
        return [(m[1], int(m[2]), int(m[3])) for r in self.runs if (m := EPISODE_RE.search(r.get("progress", "")))]

    # -- protocol --
    async def rerun(self, *, fragment_id: str = "", auto: bool = True, extra: list[WidgetState] = ()) -> None:
        """A rerun of the page, or of one fragment (``auto``: its timer's, else a widget's in it)."""
        msg = BackMsg()
        cs = msg.rerun_script
        cs.query_string = self.query
        cs.page_script_hash = self.page_hash
        cs.widget_states.widgets.extend(list(self.values.values()) + list(extra))
        if fragment_id:
            cs.fragment_id = fragment_id
            cs.is_auto_rerun = auto
        else:
            self.finished.clear()
        await self._ws.send(msg.SerializeToString())

    async def wait_finished(self, timeout: float = 60) -> None:
        await asyncio.wait_for(self.finished.wait(), timeout)

    async def _tick(self, fragment_id: str, interval: float) -> None:
        next_at = time.monotonic() + interval
        try:
            while True:
                await asyncio.sleep(max(0.0, next_at - time.monotonic()))
                next_at += interval
                await self.rerun(fragment_id=fragment_id)
        except websockets.ConnectionClosed:
            pass

    async def _read(self) -> None:
        try:
            async for raw in self._ws:
                self._handle(raw)
        except (websockets.ConnectionClosed, asyncio.CancelledError):
            pass
        except Exception as exc:  # a message we could not follow: an error of the test, reported
            self.errors.append(f"client: {type(exc).__name__}: {exc}")

    def _handle(self, raw: bytes) -> None:
        msg = ForwardMsg()
        msg.ParseFromString(raw)
        self.updated.set()
        kind = msg.WhichOneof("type")
        if kind == "new_session":
            self.page_hash = msg.new_session.page_script_hash or self.page_hash
            self._fragment_run, self._feed_drawn = list(msg.metadata.run.fragment_ids), False
            if not msg.metadata.run.fragment_ids:  # a full run: the frontend drops every timer
                for task in self.fragments.values():
                    task.cancel()
                self.fragments.clear()
        elif kind == "page_info_changed":
            self.query = msg.page_info_changed.query_string
        elif kind == "auto_rerun":
            fid, interval = msg.auto_rerun.fragment_id, msg.auto_rerun.interval
            if self.intervals.get(fid) != interval or fid not in self.fragments:  # as the frontend
                if task := self.fragments.pop(fid, None):
                    task.cancel()
                self.intervals[fid] = interval
                self.fragments[fid] = asyncio.create_task(self._tick(fid, interval))
        elif kind == "stop_auto_rerun":
            for fid in msg.stop_auto_rerun.fragment_ids:
                if task := self.fragments.pop(fid, None):
                    task.cancel()
        elif kind == "delta" and msg.delta.WhichOneof("type") == "new_element":
            self._element(msg.delta.new_element, msg.delta.fragment_id)
        elif kind == "script_finished":
            self._script_finished(msg.script_finished)
            self.finished.set()
        elif kind == "ref_hash" or msg.ref_hash:
            self.errors.append("client: got a cached-message reference it cannot resolve")

    def _script_finished(self, status: int) -> None:
        """A run that finished without drawing the frame removed it (the frontend clears the
        elements a run did not send again): its polling ends."""
        full = status == ForwardMsg.FINISHED_SUCCESSFULLY and self._fragment_run == []
        ours = status == ForwardMsg.FINISHED_FRAGMENT_RUN_SUCCESSFULLY and self.feed_fragment in (
            self._fragment_run or []
        )
        if (full or ours) and not self._feed_drawn and self.feed is not None:
            self.feed, self._feed_args, self.runs = None, "", []
            self._schedule(None)
            self._show([])

    def _element(self, el, fragment_id: str) -> None:
        kind = el.WhichOneof("type")
        if kind == "component_instance":
            self._component(el.component_instance, fragment_id)
        elif kind == "exception":
            self.errors.append(f"exception: {el.exception.type}: {el.exception.message}"[:300])
        elif kind == "alert" and el.alert.format == el.alert.ERROR:
            self.errors.append(f"error: {el.alert.body}"[:300])
        elif kind == "heading":
            self.titles.add(el.heading.body)
        elif kind in (
            "button",
            "number_input",
            "radio",
            "slider",
            "text_input",
            "multiselect",
            "selectbox",
            "checkbox",
            "button_group",
        ):
            widget = getattr(el, kind)
            if "-" in widget.id and widget.id.startswith("$$ID-"):
                self.widgets[widget.id.split("-", 2)[2]] = widget.id

    # -- the live-figures frame (ui/live_figures_assets/live_figures.js), without the drawing --
    def _component(self, ci, fragment_id: str) -> None:
        args = json.loads(ci.json_args or "{}")
        if "feed" not in args:  # another live-figures frame (the pictures): nothing live in it
            return
        self._feed_drawn = True
        self.feed_widget, self.feed_fragment = ci.id, fragment_id
        if args["feed"] == self._feed_args:  # the same render again: the feed drew newer since
            return
        self._feed_args = args["feed"]
        feed = json.loads(args["feed"])
        if self.feed is None or feed.get("token") != self.feed.get("token"):
            self._feed_since, self._feed_answered = time.monotonic(), False
        self.feed = feed
        self._shown_statuses = [(r["id"], r["status"]) for r in feed["runs"]]
        self._asked_rerun = False
        self._schedule(feed.get("every"))
        self._show(feed["runs"], json.loads(args.get("figures") or "[]"))

    def _show(self, runs: list[dict], figures: list[dict] | None = None) -> None:
        """What the frame draws: the run lines (a change of their texts is a refresh) and the charts."""
        now = time.time() * 1000
        self.runs = runs
        progress = [r.get("progress", "") for r in runs]
        if progress != self._shown_progress:
            self._shown_progress = progress
            self.changes.append(now)
        points = chart_points(figures or [])
        if points and points != self._shown_points:
            self._shown_points = points
            self.chart.append(now)

    def _schedule(self, every: float | None) -> None:
        """The frame's setTimeout(poll, every): one pending poll at a time, replaced by the next."""
        if self._timer is not None:
            self._timer.cancel()
        self._timer = None
        if every and not self._closed:
            self._timer = asyncio.get_running_loop().call_later(every, self._start_poll)

    def _start_poll(self) -> None:
        self._timer = None
        task = asyncio.create_task(self._poll())
        self._polling.add(task)
        task.add_done_callback(self._polling.discard)

    async def _poll(self) -> None:
        asked = self.feed
        if asked is None:
            return
        url = f"{self.server}{asked['url']}"
        status, view, why = await asyncio.get_running_loop().run_in_executor(_http, _get, url, asked["token"])
        if self._closed or asked is not self.feed:  # a rerun named a new feed meanwhile: its own timer runs
            return
        self.updated.set()
        if status != 200 or view is None:
            transient = (
                status == 404 and not self._feed_answered and time.monotonic() - self._feed_since < TRANSIENT_404_S
            )
            if not transient:
                self.errors.append(f"live feed: {why or f'HTTP {status} without a view'}"[:300])
            self._schedule(RETRY_S)  # the server restarted or went away: try again slowly
            return
        self.polls += 1
        self._feed_answered = True
        if not self._asked_rerun and [(r["id"], r["status"]) for r in view["runs"]] != self._shown_statuses:
            self._asked_rerun = True  # the run table's buttons must follow: the frame asks for a rerun
            self.reruns_asked += 1
            wid = self.feed_widget
            self.values[wid] = WidgetState(id=wid, json_value=json.dumps(self.reruns_asked))
            try:
                await self.rerun(fragment_id=self.feed_fragment, auto=False)
            except websockets.ConnectionClosed:
                return
        self._show(view["runs"], view.get("figures"))
        self._schedule(view.get("every"))
