"""A browserless Streamlit session: speaks the app's websocket protocol (protobuf BackMsg and
ForwardMsg on /_stcore/stream) the way the frontend does, and draws nothing.

It runs the Train page, sets widgets by their key, presses buttons, keeps the URL's query
string (?run=...&key=...) the server sets, and, like the frontend's setInterval, asks for a rerun of every
``run_every`` fragment at its interval. Each displayed episode counter change is timestamped on
arrival (the deltas of one refresh count once), so the refresh latency measured here is the
server's alone (no rendering).
"""

from __future__ import annotations

import asyncio
import re
import time

import websockets
from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg
from streamlit.proto.WidgetStates_pb2 import WidgetState

EPISODE_RE = re.compile(r"(running|paused|done|stopped|error) · episode (\d+)/(\d+)")


class ProtoSession:
    """One Streamlit session over one websocket; use from one asyncio loop."""

    def __init__(self, url: str, query: str = "") -> None:
        self.ws_url = url.replace("http://", "ws://") + "/_stcore/stream"
        self.query = query
        self.page_hash = ""
        self.widgets: dict[str, str] = {}  # user key -> widget id (the id ends in "-<key>")
        self.values: dict[str, WidgetState] = {}  # widget id -> state sent with every rerun
        self.fragments: dict[str, asyncio.Task] = {}  # the frontend's setInterval timers
        self.intervals: dict[str, float] = {}
        self.progress: dict[tuple, str] = {}  # delta path -> progress text
        self.changes: list[float] = []  # epoch ms of each change of the displayed counters
        self.errors: list[str] = []
        self._last_path: tuple = ()
        self._pass, self._changed_pass = 0, -1
        self.finished = asyncio.Event()
        self.updated = asyncio.Event()  # set on every message received
        self.titles: set[str] = set()  # "title" texts seen (st.title: the page that ran)
        self._ws = None
        self._reader: asyncio.Task | None = None

    async def open(self) -> None:
        self._ws = await websockets.connect(self.ws_url, subprotocols=["streamlit"], max_size=None)
        self._reader = asyncio.create_task(self._read())
        await self.rerun()
        await self.wait_finished()

    async def close(self) -> None:
        for task in self.fragments.values():
            task.cancel()
        if self._ws is not None:
            await self._ws.close()
        if self._reader is not None:
            self._reader.cancel()

    # -- what a user does --
    def set_float(self, key: str, value: float) -> None:
        """A float number_input (the form's Seeds and Episodes)."""
        wid = self.widgets[key]
        self.values[wid] = WidgetState(id=wid, double_value=float(value))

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

    def keys(self) -> list[str]:
        """The capabilities (?key=) of the runs this session started."""
        return re.findall(r"(?:^|&)key=([^&]+)", self.query)

    def counters(self) -> list[tuple[str, int, int]]:
        return [(m[1], int(m[2]), int(m[3])) for t in self.progress.values() if (m := EPISODE_RE.search(t))]

    # -- protocol --
    async def rerun(self, *, fragment_id: str = "", extra: list[WidgetState] = ()) -> None:
        msg = BackMsg()
        cs = msg.rerun_script
        cs.query_string = self.query
        cs.page_script_hash = self.page_hash
        cs.widget_states.widgets.extend(list(self.values.values()) + list(extra))
        if fragment_id:
            cs.fragment_id = fragment_id
            cs.is_auto_rerun = True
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
            self._element(msg.delta.new_element, tuple(msg.metadata.delta_path))
        elif kind == "script_finished":
            self.finished.set()
        elif kind == "ref_hash" or msg.ref_hash:
            self.errors.append("client: got a cached-message reference it cannot resolve")

    def _element(self, el, path: tuple) -> None:
        kind = el.WhichOneof("type")
        if kind == "progress":
            if path <= self._last_path:  # a refresh sends every run line in order: a new one began
                self._pass += 1
            self._last_path = path
            if self.progress.get(path) != el.progress.text and self._pass != self._changed_pass:
                self.changes.append(time.time() * 1000)  # count each refresh once
                self._changed_pass = self._pass
            self.progress[path] = el.progress.text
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
