"""Demonstrations in the run store: owned by one browser, bounded, exported and imported as
CSV byte for byte; untrusted files and browser steps refused in one line."""

from __future__ import annotations

import numpy as np
import pytest

from rlinf.core import demos
from rlinf.core.demos import DEMO_COLUMNS, DemoError
from rlinf.core.exact import solve
from rlinf.core.policy import softmax_policy
from rlinf.store import demos as store_demos
from rlinf.store.demos import DemoLimit, DemoStore, NotOwner, agent_demos, demos_csv_text, read_demos_csv
from rlinf.store.export import TableFileError
from rlinf.store.runstore import ROW_COLUMNS, RunStore

PATH = [[36, 0, -1, 24]] + [[24 + i, 1, -1, 25 + i] for i in range(11)] + [[35, 2, -1, 47]]


@pytest.fixture
def store(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as runs:
        yield DemoStore(runs)


def test_an_episode_from_the_browser_is_kept_and_read_back(store, cliff_mdp):
    demo_id = store.create("CliffWalking-v1", "alice")
    assert store.append_episode(demo_id, "alice", cliff_mdp, demos.from_steps(PATH)) == 0
    assert store.append_episode(demo_id, "alice", cliff_mdp, demos.from_steps([[36, 1, -100, 36]])) == 1
    (record,) = store.list_sets("alice")
    assert (record.demo_id, record.env, record.episodes, record.steps) == (demo_id, "CliffWalking-v1", 2, 14)
    _, steps = store.get(demo_id)
    assert steps.episode.tolist() == [0] * 13 + [1] and steps.t.tolist() == list(range(13)) + [0]
    assert steps.state.tolist()[:3] == [36, 24, 25] and steps.next_state.tolist()[-2:] == [47, 36]
    assert steps.reward.tolist()[-1] == -100.0


def test_a_set_is_its_owners_only(store, cliff_mdp):
    demo_id = store.create("CliffWalking-v1", "alice")
    assert store.list_sets("bob") == [] and len(store.list_sets(None, everyone=True)) == 1
    with pytest.raises(NotOwner, match="belongs to another browser"):
        store.append_episode(demo_id, "bob", cliff_mdp, demos.from_steps(PATH))
    with pytest.raises(NotOwner):
        store.delete(demo_id, "bob")
    imported = store.import_sets(demos.from_steps(PATH, "from-cli"), "CliffWalking-v1", None)
    with pytest.raises(NotOwner):  # a CLI import belongs to no browser
        store.delete(imported[0], None)
    store.delete(demo_id, "alice")
    assert store.list_sets("alice") == []


def test_the_ceilings_hold(store, cliff_mdp, monkeypatch):
    monkeypatch.setattr(store_demos, "MAX_DEMOS_PER_OWNER", 2)
    monkeypatch.setattr(store_demos, "MAX_DEMOS", 3)
    monkeypatch.setattr(store_demos, "MAX_DEMO_STEPS", 20)
    a = store.create("CliffWalking-v1", "alice")
    store.create("CliffWalking-v1", "alice")
    with pytest.raises(DemoLimit, match="the most one browser may"):
        store.create("CliffWalking-v1", "alice")
    store.create("CliffWalking-v1", "bob")
    with pytest.raises(DemoLimit, match="at most 3 demonstration sets"):
        store.create("CliffWalking-v1", "carol")
    store.append_episode(a, "alice", cliff_mdp, demos.from_steps(PATH))
    with pytest.raises(DemoLimit, match="at most 20 demonstration steps"):
        store.append_episode(a, "alice", cliff_mdp, demos.from_steps(PATH))
    monkeypatch.setattr(store_demos, "MAX_EPISODES", 1)
    with pytest.raises(DemoLimit, match="1 episodes, the most a set keeps"):
        store.append_episode(a, "alice", cliff_mdp, demos.from_steps([[36, 1, -100, 36]]))
    assert store.get(a)[0].steps == 13  # nothing of a refused write was kept


@pytest.mark.parametrize(
    ("steps", "message"),
    [
        ("not a list", "a list of 1 to"),
        ([[36, 0, -1]], "step 1 is not"),
        ([[36, 0.5, -1, 24]], "step 1 is not"),
        ([[36, True, -1, 24]], "step 1 is not"),
        ([[36, 4, -1, 24]], "action 4 is out of range 0..3"),
        ([[36, 0, -1, 25]], "cannot lead to state 25"),
        ([[36, 0, -5, 24]], "with reward -5"),
        ([[24, 0, -1, 12]], "not a start state"),
        ([[36, 0, -1, 24], [25, 1, -1, 26]], "does not follow"),
    ],
)
def test_steps_the_world_cannot_make_are_refused(store, cliff_mdp, steps, message):
    demo_id = store.create("CliffWalking-v1", "alice")
    with pytest.raises(DemoError, match=message):
        store.append_episode(demo_id, "alice", cliff_mdp, demos.from_steps(steps))
    assert store.get(demo_id)[0].steps == 0


def test_csv_round_trip_is_byte_for_byte(store, cliff_mdp):
    pi = softmax_policy(solve(cliff_mdp, "soft", beta=3.0, gamma=0.95).q)
    sampled = demos.check(cliff_mdp, demos.sample(cliff_mdp, pi, episodes=5, max_steps=100, seed=0, demo_id="s3"))
    text = demos_csv_text(sampled)
    assert text.splitlines()[0] == ",".join(DEMO_COLUMNS) == "demo_id,episode,t,state,action,reward,next_state"
    (demo_id,) = store.import_sets(demos.check(cliff_mdp, read_demos_csv(text.encode())), "CliffWalking-v1", None)
    assert demo_id == "s3" and demos_csv_text(store.get("s3")[1]) == text
    with pytest.raises(ValueError, match="already stored"):
        store.import_sets(read_demos_csv(text.encode()), "CliffWalking-v1", None)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "the file is empty"),
        (b"run_id,env,algo\nx,y,z\n", "not a demonstrations CSV: expected the header"),
        (b"demo_id,episode,t,state,action,reward,next_state\n", "header but no steps"),
        (b"demo_id,episode,t,state,action,reward,next_state\nd,0,0,36,up,-1,24\n", "action 'up' is not a 64-bit"),
        (b"demo_id,episode,t,state,action,reward,next_state\nd,0,0,36,0,nan,24\n", "not a finite number"),
        (b"demo_id,episode,t,state,action,reward,next_state\n=cmd,0,0,36,0,-1,24\n", "not a plain name"),
        (b"demo_id,episode,t,state,action,reward,next_state\nd,0,0,36\n", "row 2 has 4 fields"),
        (b"\x00\x01binary", "binary data"),
    ],
)
def test_a_file_that_is_not_demonstrations_is_refused_in_one_line(data, message):
    with pytest.raises(TableFileError, match=message) as info:
        read_demos_csv(data)
    assert "\n" not in str(info.value)


def test_rollouts_of_a_stored_agent_are_a_demonstration_of_its_world(tmp_path, cliff_mdp):
    with RunStore(tmp_path / "runs.sqlite") as runs:
        q = solve(cliff_mdp, "soft", beta=5.0, gamma=0.95).q
        config = {"env": "CliffWalking-v1", "algo": "soft", "seeds": 1, "seed": 0, "episodes": 1, "beta": 5.0}
        runs.create_run("agent-1", config)
        whole = {"seed", "episode", "length", "truncated", "world_rev"}
        rows = {c: np.zeros(1, dtype=np.int64 if c in whole else np.float64) for c in ROW_COLUMNS}
        runs.append_chunk(
            "agent-1",
            rows,
            q=q[None],
            rng=np.zeros((1, 4), np.uint64),
            visits=np.zeros((1, 48), np.int64),
            episodes_done=1,
        )
        mdp, d = agent_demos(runs, "agent-1", episodes=200, max_steps=200, seed=0)
        demos.check(mdp, d)
        assert d.n_episodes == 200 and set(d.demo_id) == {"agent-1"}
        # its actions follow the stored softmax policy: the first move's frequencies are π(·|start)
        first = np.bincount(d.action[d.t == 0], minlength=4) / 200
        np.testing.assert_allclose(first, softmax_policy(q)[36], atol=0.08)
