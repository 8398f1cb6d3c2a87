"""Followers share one scene computation (lab.server.shared_scene): whichever follower leads,
and whenever a follower joined or skipped frames, every follower ends with the same scene —
the same bytes for every body's pose and the ghost's — and it is the presenter's arm (within
the motion of one control step: the presenter's MuJoCo data holds the kinematics of the step's
start, a follower computes them for the qpos the step ended with)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from helpers import wait_until

from lab.server.app import LabServer
from lab.server.protocol_client import ProtocolClient
from lab.server.shared_scene import shared_scene
from lessons import LESSONS

#: The scene nodes compared: the arm's batched meshes and the reference ghost's bodies.
NODES = ("/bodies/", "/ghost/")


def scene_state(client: ProtocolClient) -> dict[tuple[str, str], Any]:
    """What the client's scene shows now: per node and property, the newest value received."""
    state: dict[tuple[str, str], Any] = {}
    for message in client.messages():
        name = str(message.get("name") or "")
        if not name.startswith(NODES):
            continue
        kind = message.get("type")
        if kind == "SceneNodeUpdateMessage":
            for key, value in message["updates"].items():
                state[(name, key)] = value
        elif kind in ("SetPositionMessage", "SetOrientationMessage"):
            state[(name, kind)] = message.get("position", message.get("wxyz"))
    return state


def test_every_follower_ends_with_the_presenters_scene_whoever_led_and_whenever_it_joined() -> None:
    server = LabServer(LESSONS, "pid_terms", port=0, render_processes=0, present=True)
    try:
        with ProtocolClient(server.url, binary=True) as presenter:
            wait_until(lambda: server.presenter_session() is not None, what="the presenter")
            session = server.presenter_session()
            assert session is not None
            followers = [ProtocolClient(server.follower_url or "", binary=True) for _ in range(3)]
            try:
                wait_until(lambda: len(server.followers) == 3, what="three followers")
                presenter.click_button(presenter.gui_uuid("Run"), "New step")  # the arm moves
                time.sleep(1.0)
                shared = shared_scene(session)
                views = [server.followers[cid] for cid in sorted(server.followers)]
                lead = views.index(shared._lead)  # type: ignore[arg-type]
                followers.pop(lead).close()  # the lead leaves: another one leads
                wait_until(lambda: shared._lead not in (None, views[lead]), what="a new lead")
                time.sleep(0.5)
                late = ProtocolClient(server.follower_url or "", binary=True)  # joins late
                followers.append(late)
                presenter.click_button(presenter.gui_uuid("Run"), "New step")
                time.sleep(1.5)
                session._stop.set()  # the presenter's arm stops where it is: nothing new comes
                time.sleep(1.0)
                states = [scene_state(follower) for follower in followers]
                poses = [k for k in states[0] if k[1] in ("batched_wxyzs", "batched_positions")]
                assert poses, "the followers show the arm's poses"
                for state in states[1:]:
                    differing = sorted(
                        k
                        for k in state.keys() | states[0].keys()
                        if state.get(k) != states[0].get(k)
                    )
                    assert not differing, f"every follower shows the same scene: {differing}"
                presented = scene_state(presenter)
                for key in poses:
                    theirs = np.frombuffer(presented[key], dtype=np.float32)
                    ours = np.frombuffer(states[0][key], dtype=np.float32)
                    np.testing.assert_allclose(ours, theirs, atol=2e-3, err_msg=str(key))
            finally:
                for follower in followers:
                    follower.close()
    finally:
        server.stop()
