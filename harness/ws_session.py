"""A crafted Streamlit client for tests: one websocket session on a loopback server, sending the
BackMsgs a browser would (or would never) send and reading what each script run drew."""

from __future__ import annotations

import contextlib
import secrets
import time
from dataclasses import dataclass, field

from streamlit.proto.BackMsg_pb2 import BackMsg
from streamlit.proto.ForwardMsg_pb2 import ForwardMsg
from streamlit.proto.WidgetStates_pb2 import WidgetState
from websockets.sync.client import ClientConnection, connect

from ui.identity import COOKIE


@dataclass
class Drawn:
    """What one script run sent (and the runs it asked for with st.rerun): component ids by
    name, error texts, other texts, how it ended."""

    components: dict[str, list[str]] = field(default_factory=dict)
    errors: list[str] = field(default_factory=list)
    texts: list[str] = field(default_factory=list)
    finished: int | None = None


class WsSession:
    """One session; ``run`` asks for a script run with the given widget states and waits for its end."""

    def __init__(self, url: str, timeout: float = 60.0) -> None:
        self.url, self.timeout = url, timeout
        self.ws: ClientConnection | None = None
        self._stack = contextlib.ExitStack()

    def __enter__(self) -> WsSession:
        self.ws = self._stack.enter_context(
            connect(
                self.url.replace("http://", "ws://") + "/_stcore/stream",
                subprotocols=["streamlit"],
                origin=self.url,
                max_size=None,
                open_timeout=self.timeout,
                additional_headers={"Cookie": f"{COOKIE}={secrets.token_urlsafe(24)}"},
            )
        )
        return self

    def __exit__(self, *exc) -> None:
        self._stack.close()

    def run(self, page: str = "", widgets: list[WidgetState] = ()) -> Drawn:
        msg = BackMsg()
        msg.rerun_script.page_name = page
        msg.rerun_script.widget_states.widgets.extend(widgets)
        self.ws.send(msg.SerializeToString())
        drawn, deadline = Drawn(), time.monotonic() + self.timeout
        while drawn.finished is None:
            fwd = ForwardMsg.FromString(self.ws.recv(timeout=max(0.1, deadline - time.monotonic())))
            kind = fwd.WhichOneof("type")
            if kind == "delta" and fwd.delta.WhichOneof("type") == "new_element":
                _read(fwd.delta.new_element, drawn)
            elif kind == "script_finished" and fwd.script_finished != ForwardMsg.FINISHED_EARLY_FOR_RERUN:
                drawn.finished = fwd.script_finished  # an st.rerun()'s run is read on
        return drawn


def _read(el, drawn: Drawn) -> None:
    kind = el.WhichOneof("type")
    if kind == "component_instance":
        drawn.components.setdefault(el.component_instance.component_name, []).append(el.component_instance.id)
    elif kind == "exception":
        drawn.errors.append(f"{el.exception.type}: {el.exception.message}")
    elif kind == "alert" and el.alert.format == el.alert.ERROR:
        drawn.errors.append(el.alert.body)
    elif kind in ("markdown", "text"):
        drawn.texts.append(getattr(el, kind).body)
