"""The Deep: multi-goal page headless (AppTest): Start trains SAC and TD3 in the background and
each refresh (an explicit run here) shows more chunks, episodes and fresh rollouts in words and
in the live figures; β applied while it trains is marked on the curves; another session sees and
controls none of it; Stop ends it; bad input and full caps are one st.error line and lose nothing;
without JAX the page is the one-line install hint."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest
from streamlit.testing.v1 import AppTest

from ui import deep_runs, state

pytestmark = pytest.mark.deep
PAGE = "pages/deep_multigoal.py"


def texts(at: AppTest) -> str:
    return "\n".join(t.value for t in at.text)


def chunk(at: AppTest) -> int:
    found = re.search(r"chunk (\d+) of", texts(at))
    return int(found.group(1)) if found else -1


def figures(at: AppTest) -> list[dict]:
    """The live figures handed to the component (ui.live_figures), as the browser receives them."""
    (frame,) = [e for e in at.get("component_instance")]
    return json.loads(json.loads(frame.proto.json_args)["figures"])


def refresh_until(at: AppTest, ok, timeout: float = 300.0) -> None:
    deadline = time.monotonic() + timeout
    while not ok(at):
        assert time.monotonic() < deadline, texts(at)
        time.sleep(0.5)
        at.run()
        assert not at.exception, [e.message for e in at.exception]


def click(at: AppTest, key: str) -> None:
    at.button(key=key).click()
    at.run()
    assert not at.exception, [e.message for e in at.exception]


def test_start_trains_in_the_background_beta_is_marked_and_stop_ends_it(open_page):
    at = open_page(PAGE)
    assert at.title[0].value == "Deep: multi-goal" and not at.error
    assert [f["layout"]["title"]["text"] for f in figures(at)] == [  # the empty world, before any run
        "SAC: rollouts from the start",
        "TD3: rollouts from the start",
    ]
    at.number_input(key="dmg-steps").set_value(200_000)  # long enough never to end by itself here
    click(at, "dmg-start")
    refresh_until(at, lambda a: chunk(a) >= 1)
    first, first_figs = chunk(at), figures(at)
    refresh_until(at, lambda a: chunk(a) >= first + 2)
    figs = figures(at)
    assert len(figs) == 5  # two rollout planes, the curves, two Q contours
    curve_x = [t for t in figs[2]["data"] if t.get("mode") == "lines"]
    assert [t["name"] for t in curve_x] == ["SAC (soft, α = 1/β)", "TD3 (hard)"]
    lines = [t for t in texts(at).splitlines() if "trajectories drawn: 32" in t]  # 2 seeds × 16 rollouts
    assert len(lines) == 2 and lines[0].startswith("SAC:") and lines[1].startswith("TD3:")
    plane = figs[0]
    assert plane["layout"]["xaxis"]["range"] == [-7, 7] and len(plane["layout"]["shapes"]) == 4  # the goals
    assert plane["data"][0] != first_figs[0]["data"][0]  # fresh rollouts after each chunk
    assert figs[3]["data"][0]["type"] == "contour" and figs[4]["data"][0]["type"] == "contour"

    at.number_input(key="dmg-beta").set_value(2.0)
    click(at, "dmg-beta-apply")
    refresh_until(at, lambda a: re.search(r"· β = 2\b", texts(a)) is not None)
    marks = [a["text"] for a in figures(at)[2]["layout"]["annotations"]]
    assert marks == ["β → 2"]

    other = open_page(PAGE)  # another browser (session) sees none of it and controls nothing
    assert chunk(other) == -1 and other.button(key="dmg-stop").disabled
    assert other.button(key="dmg-beta-apply").disabled and "Press" in other.info[0].value
    (run,) = [r for r in deep_runs.registry()._runs.values() if r.alive]
    click(at, "dmg-stop")
    assert not run.alive and "stopped by you" in texts(at)
    assert at.button(key="dmg-start").disabled is False


def test_bad_input_and_full_caps_are_one_line_each(open_page):
    at = open_page(PAGE)
    at.number_input(key="dmg-seeds").set_value(0)
    at.run()
    assert len(at.error) == 1 and "seeds per learner must be a whole number in 1..8, got 0" in at.error[0].value
    assert at.button(key="dmg-start").disabled
    assert at.number_input(key="dmg-seeds").value == 0  # what was typed stays
    at.number_input(key="dmg-seeds").set_value(1)
    at.run()
    assert not at.error and not at.button(key="dmg-start").disabled
    held = [state.manager().take_slot("other work") for _ in range(state.MAX_ACTIVE)]  # the server is full
    try:
        click(at, "dmg-start")
        (error,) = at.error
        assert "this server's cap is" in error.value and "then run the deep multi-goal training" in error.value
        assert not any("chunk" in t for t in texts(at).splitlines())
    finally:
        for slot in held:
            slot.release()


BLOCK_JAX = """import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split('.')[0] in ('jax', 'jaxlib', 'optax', 'equinox'):
            raise ImportError(name)
sys.meta_path.insert(0, Block())
"""
WITHOUT_JAX = """import json, sys
from streamlit.testing.v1 import AppTest
at = AppTest.from_file(sys.argv[1], default_timeout=120)
at.run()
seen = {}
for page in ("pages/deep_multigoal.py", "pages/multigoal.py", "app.py"):
    at.switch_page(page)
    at.run()
    seen[page] = {"errors": [e.value for e in at.error], "exceptions": [e.message for e in at.exception],
                  "buttons": [b.key for b in at.button]}
try:
    import jax  # noqa: F401
    seen["jax"] = "imported"
except ImportError:
    seen["jax"] = "blocked"
print(json.dumps(seen))
"""


def test_without_jax_the_page_says_how_to_install_the_extra_and_the_others_work(tmp_path):
    """A real interpreter where importing jax fails: the deep page is one st.error line, the
    install hint, and no widget; the tabular pages run as ever."""
    (tmp_path / "sitecustomize.py").write_text(BLOCK_JAX)
    root = Path(__file__).resolve().parents[2]
    env = {"PYTHONPATH": f"{tmp_path}:{root}", "PATH": "/usr/bin:/bin", "RLINF_DB": str(tmp_path / "runs.sqlite")}
    proc = subprocess.run(
        [sys.executable, "-c", WITHOUT_JAX, str(root / "app.py")], capture_output=True, text=True, env=env, cwd=root
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    seen = json.loads(proc.stdout.strip().splitlines()[-1])
    assert seen["jax"] == "blocked"
    deep = seen["pages/deep_multigoal.py"]
    assert deep["errors"] == ["the deep learners need JAX: pip install '.[deep]' (or pip install 'rlinf[deep]')"]
    assert deep["exceptions"] == [] and not [k for k in deep["buttons"] if k and k.startswith("dmg-")]
    for page in ("pages/multigoal.py", "app.py"):
        assert seen[page]["exceptions"] == [] and seen[page]["errors"] == [], seen[page]
