"""Widget values that Python's JSON decoder refuses never reach Streamlit.

A component's value (the Play grid's episodes, the live figures' rerun counter) and every other
widget value sent as JSON is decoded by Streamlit before any page code runs
(``SessionState.on_script_will_rerun``). A value it cannot decode (a 5,000-digit integer, over
Python's 4,300-digit conversion limit; broken JSON; nesting deeper than the recursion limit) raises
there, and is kept: every later message of that session raises again until it reconnects. This
ASGI middleware (an ``st.App`` ``middleware`` entry) drops such a value from the websocket's
BackMsg, so the widget keeps the value it had and the session keeps answering.
"""

from __future__ import annotations

import json
import logging

from google.protobuf.message import DecodeError
from starlette.types import ASGIApp, Message, Receive, Scope, Send
from streamlit.proto.BackMsg_pb2 import BackMsg

STREAM = "/_stcore/stream"
JSON_FIELDS = frozenset({"json_value", "json_trigger_value"})
"""The WidgetState fields Streamlit decodes with ``json.loads``."""
_log = logging.getLogger("rlinf.widget_json")


def decodes(text: str) -> bool:
    """Whether Streamlit's ``json.loads`` reads ``text`` without raising."""
    try:
        json.loads(text)
    except (ValueError, RecursionError):  # int digits, syntax (JSONDecodeError), nesting
        return False
    return True


def _bad(state) -> bool:
    field = state.WhichOneof("value")
    return field in JSON_FIELDS and not decodes(getattr(state, field))


def cleaned(raw: bytes) -> bytes | None:
    """``raw`` (a BackMsg) without its undecodable JSON widget values; None if it has none."""
    try:
        msg = BackMsg.FromString(raw)
    except DecodeError:
        return None  # not ours to judge: Streamlit refuses it as it does today
    if msg.WhichOneof("type") != "rerun_script":
        return None
    widgets = msg.rerun_script.widget_states.widgets
    bad = [i for i, state in enumerate(widgets) if _bad(state)]
    if not bad:
        return None
    for i in reversed(bad):
        del widgets[i]
    return msg.SerializeToString()


class SafeWidgetJson:
    """Rewrites the app websocket's incoming BackMsgs with :func:`cleaned`."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "websocket" or not scope.get("path", "").endswith(STREAM):
            await self.app(scope, receive, send)
            return

        logged = False

        async def checked() -> Message:
            nonlocal logged
            message = await receive()
            raw = message.get("bytes") if message["type"] == "websocket.receive" else None
            if raw and (fixed := cleaned(raw)) is not None:
                if not logged:  # once a connection: a flood fills no log
                    logged = True
                    _log.warning("dropped a widget value that is not JSON Python can read (%s)", scope.get("client"))
                return {**message, "bytes": fixed}
            return message

        await self.app(scope, checked, send)
