"""Debian's chromium (never a downloaded browser) and JS probes into the dashboard's pages."""

from __future__ import annotations

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]

PLOTS = """[...document.querySelectorAll('.js-plotly-plot'),
    ...[...document.querySelectorAll('iframe')].flatMap(f => {
        try { return [...f.contentDocument.querySelectorAll('.js-plotly-plot')]; } catch (e) { return []; } })]"""
"""A JS expression: every plotly chart of the page, the live ones in same-origin component frames too."""


CURVES = """(() => { const f = document.querySelector('.st-key-curves iframe');
    const d = f && f.contentDocument; return d ? [...d.querySelectorAll('.uplot')].map(el => el._uplot) : []; })()"""
"""A JS expression: the live view's canvas charts (uPlot instances: return, length, entropy)."""


def curves_js(body: str) -> str:
    """A page function whose ``body`` sees ``curves`` (:data:`CURVES`)."""
    return "() => { const curves = " + CURVES + "; " + body + " }"


def live(page):
    """The live view's frame (ui.live_feed): its run lines ("running · episode n/N") and curves."""
    return page.frame_locator(".st-key-curves iframe")


def plots_js(body: str) -> str:
    """A page function whose ``body`` sees ``plots`` (:data:`PLOTS`)."""
    return "() => { const plots = " + PLOTS + "; " + body + " }"


SETTLED = "[data-testid='stApp'][data-test-script-state='notRunning']"
"""The app when no script run is going on (Streamlit's own attribute on its root element)."""


def settled(page, timeout: float = 30_000) -> None:
    """Wait until Streamlit has finished running the page's script (and any fragment tick)."""
    page.locator(SETTLED).wait_for(state="attached", timeout=timeout)


def choose(page, field, option, tries: int = 3) -> None:
    """Pick ``option`` (its text, or a pattern) in the selectbox ``field`` (a Locator). A click
    that lands during a rerun opens nothing, or a list the rerun redraws shut: open it again."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for attempt in range(tries):
        field.scroll_into_view_if_needed()
        field.click()
        try:
            page.get_by_role("option", name=option, exact=True).click(timeout=10_000)
            return
        except PlaywrightTimeout:
            if attempt == tries - 1:
                raise
            page.keyboard.press("Escape")
