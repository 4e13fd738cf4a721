"""What the server `streamlit run app.py` starts adds to Streamlit's: the live feed's route, the
route that gives a browser its identity cookie (ui.identity), an exact-origin check on the
socket and every state-changing request (ui.origin), widget values Streamlit could not
decode dropped from the socket's messages (ui.widget_json), the training kernel compiled and
the page runs' first-use imports loaded as the server starts (rlinf.core.warmup, ui.preload) and
a clean stop.

uvicorn (Streamlit 1.68's server) ends a SIGTERM by restoring the default handler and raising
the signal again once it has shut down, so the process dies without running atexit handlers;
the lifespan's exit is where the server still runs code as it stops: every training run is
stopped at a chunk boundary, saved and left ``interrupted`` (continuable after a restart).
"""

from __future__ import annotations

import asyncio
import contextlib

from starlette.middleware import Middleware

from rlinf.core.warmup import warm_in_background
from rlinf.live import shutdown_all
from ui import identity, live_feed, origin, widget_json
from ui.preload import preload_in_background


@contextlib.asynccontextmanager
async def lifespan(_app):
    warm_in_background()  # the kernel compiles while the first page loads, not after the first Start
    preload_in_background()
    yield None
    await asyncio.to_thread(shutdown_all)


OPTIONS = {
    "routes": live_feed.ROUTES + identity.ROUTES,
    "lifespan": lifespan,
    "middleware": [  # wrap Streamlit's: its socket too
        Middleware(origin.ExactOrigin),  # ui.origin
        Middleware(widget_json.SafeWidgetJson),  # undecodable widget JSON dropped (ui.widget_json)
    ],
}
"""Keyword arguments of app.py's ``st.App``."""
