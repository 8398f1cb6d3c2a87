"""A real Chromium page: the lab loads, the arm is drawn, and a slider move redraws the plot."""

from __future__ import annotations

import io
import math
import time
from typing import Any

import mujoco
import numpy as np
import pytest
from helpers import PAGE_WAIT_S, wait_until
from PIL import Image

from lab.server.app import LabServer

pytestmark = pytest.mark.browser

VIEWPORT = {"width": 1400, "height": 850}
#: Software WebGL compiles the scene's shaders on the page's thread: on a busy machine a page can
#: stop answering for 20 s and more while it does (measured: 15–25 s for the impedance lesson).
PAGE_TIMEOUT_MS = 90_000
#: How long a test looks again for the arm or the wall to be drawn [s].
DRAW_DEADLINE_S = 60.0


def new_context(browser: Any) -> Any:
    context = browser.new_context(viewport=VIEWPORT)
    context.set_default_timeout(PAGE_TIMEOUT_MS)
    return context


@pytest.fixture
def page(browser, server: LabServer):
    context = new_context(browser)
    tab = context.new_page()
    tab.goto(server.url)
    yield tab
    context.close()


def project(camera, point_world: np.ndarray) -> tuple[float, float]:
    """Pixel of a world point in the browser's canvas (viser cameras: OpenCV, +z forward)."""
    R_world_camera = np.zeros(9)
    mujoco.mju_quat2Mat(R_world_camera, np.asarray(camera.wxyz, dtype=float))
    R_world_camera = R_world_camera.reshape(3, 3)
    p_camera = R_world_camera.T @ (point_world - np.asarray(camera.position))
    focal_px = 0.5 * camera.image_height / math.tan(0.5 * camera.fov)
    u = camera.image_width / 2 + focal_px * p_camera[0] / p_camera[2]
    v = camera.image_height / 2 + focal_px * p_camera[1] / p_camera[2]
    return u, v


def latest_session(server: LabServer):
    sessions = server.sessions
    return sessions[max(sessions)] if sessions else None


def report_src(page) -> str | None:
    images = page.locator("img[src^='blob:']")
    return images.first.get_attribute("src") if images.count() else None


def test_the_page_loads_and_draws_the_arm_where_the_camera_sees_it(page, server: LabServer) -> None:
    wait_until(lambda: latest_session(server) is not None, PAGE_WAIT_S, "the tab's session")
    session = latest_session(server)
    wait_until(lambda: session.stats.frames > 10, PAGE_WAIT_S, "live frames")
    page.wait_for_selector("canvas")
    camera = session.client.camera
    canvas = page.locator("canvas").first
    data = session.simulation.data
    model = session.model
    pedestal = data.geom_xpos[model.geom("pedestal").id]
    # Software WebGL draws a few frames per second, slower on a busy machine: look again until
    # the arm has been drawn (or give up and let the assertions say what is seen).
    deadline = time.perf_counter() + DRAW_DEADLINE_S
    while True:
        time.sleep(1.0)
        shot = np.asarray(Image.open(io.BytesIO(canvas.screenshot())).convert("RGB"), dtype=float)
        scale = shot.shape[1] / camera.image_width  # device pixels per CSS pixel
        u, v = project(camera, pedestal)
        row, col = int(v * scale), int(u * scale)
        assert 0 <= row < shot.shape[0] and 0 <= col < shot.shape[1], (
            f"the pedestal projects off the canvas: {u:.0f}, {v:.0f}"
        )
        patch = shot[row - 3 : row + 4, col - 3 : col + 4].reshape(-1, 3)
        if patch.mean() < 130 or time.perf_counter() > deadline:
            break
    sky = shot[5:15, 5:15].reshape(-1, 3)
    assert patch.mean() < 130, (
        f"the dark pedestal should be drawn at ({u:.0f}, {v:.0f}); pixels there average {patch.mean():.0f}"
    )
    assert sky.mean() > 180, f"the background should be light; it averages {sky.mean():.0f}"
    assert np.abs(patch.mean(axis=0) - sky.mean(axis=0)).max() > 60
    # Control: a point well above the arm projects onto empty, light background.
    u_empty, v_empty = project(camera, pedestal + np.array([0.0, 0.0, 1.3]))
    r, c = int(v_empty * scale), int(u_empty * scale)
    if 3 <= r < shot.shape[0] - 3 and 3 <= c < shot.shape[1] - 3:
        empty = shot[r - 3 : r + 4, c - 3 : c + 4]
        assert empty.mean() > 180, (
            f"empty space above the arm should be light, got {empty.mean():.0f}"
        )


def test_moving_the_kp_slider_redraws_the_report_plot(page, server: LabServer) -> None:
    wait_until(lambda: latest_session(server) is not None, PAGE_WAIT_S, "the tab's session")
    session = latest_session(server)
    wait_until(
        lambda: report_src(page) is not None and session.stats.reports >= 1,
        30,
        "the first report image",
    )
    before = report_src(page)
    reports = session.stats.reports
    thumb = (
        page.locator("label", has_text="Kp [N")
        .first.locator("xpath=ancestor::div[3]")
        .locator("[role=slider]")
    )
    thumb.focus()
    for _ in range(20):
        thumb.press("ArrowRight")
    wait_until(
        lambda: session.params.kp == pytest.approx(30.0),
        PAGE_WAIT_S,
        "Kp to reach 30 (20 steps of 0.5)",
    )

    def final_report_shown() -> bool:
        last = session.tab.report.last
        return (
            last is not None
            and last.run.params.kp == pytest.approx(30.0)
            and report_src(page) != before
        )

    # Latest value wins: whatever was skipped during the key presses, the final plot is Kp = 30.
    wait_until(final_report_shown, PAGE_WAIT_S, "the report of Kp = 30 in the page")
    assert session.stats.reports > reports


@pytest.fixture(scope="module")
def task_space_server():
    import task_space_probe

    lab_server = LabServer(
        {"task_space_probe": task_space_probe.LESSON}, "task_space_probe", port=0
    )
    yield lab_server
    lab_server.stop()


def test_dragging_the_target_gizmo_with_the_mouse_moves_x_d_and_stays_in_its_box(
    browser, task_space_server: LabServer
) -> None:
    context = new_context(browser)
    page = context.new_page()
    try:
        page.goto(task_space_server.url)
        wait_until(
            lambda: latest_session(task_space_server) is not None, PAGE_WAIT_S, "the tab's session"
        )
        session = latest_session(task_space_server)
        wait_until(lambda: session.stats.frames > 10, PAGE_WAIT_S, "live frames")
        page.wait_for_selector("canvas")
        time.sleep(3.0)  # software WebGL draws a few frames per second
        camera = session.client.camera
        box = page.locator("canvas").first.bounding_box()
        start = session.simulation.controller.x_d_m.copy()
        # Grab the gizmo's x arrow (it points along +x from x_d) and pull it 80 px along +x.
        u, v = project(camera, start + np.array([0.15, 0.0, 0.0]))
        x = box["x"] + u * box["width"] / camera.image_width
        y = box["y"] + v * box["height"] / camera.image_height
        page.mouse.move(x, y)
        page.mouse.down()
        for k in range(10):
            page.mouse.move(x + 8 * (k + 1), y)
            time.sleep(0.05)
        page.mouse.up()
        target = task_space_server.lessons["task_space_probe"].target
        wait_until(
            lambda: session.simulation.controller.x_d_m[0] > start[0] + 0.05,
            10,
            "x_d to move along +x with the drag",
        )
        moved = session.simulation.controller.x_d_m
        assert moved[0] <= target.high_m[0] + 1e-9, f"x_d left its box: {moved}"
        assert moved[2] == pytest.approx(start[2], abs=0.02), "an x drag must not move z"
    finally:
        context.close()


def test_the_wall_is_drawn_where_the_physics_has_it_not_where_the_mjcf_put_it(browser) -> None:
    from lessons import LESSONS

    lab_server = LabServer(
        {"impedance_admittance": LESSONS["impedance_admittance"]}, "impedance_admittance", port=0
    )
    context = new_context(browser)
    page = context.new_page()
    try:
        page.goto(lab_server.url)
        wait_until(lambda: latest_session(lab_server) is not None, PAGE_WAIT_S, "the tab's session")
        session = latest_session(lab_server)
        wait_until(lambda: session.stats.frames > 10, PAGE_WAIT_S, "live frames")
        page.wait_for_selector("canvas")
        camera = session.client.camera
        canvas = page.locator("canvas").first
        model = session.simulation.model
        wall = model.body("wall").id
        half = model.geom_size[model.geom("wall_box").id]
        # A point on the wall's face towards the camera, above the arm, where nothing else is.
        on_wall = model.body_pos[wall] + np.array([-half[0], -0.5 * half[1], 0.55])
        in_mjcf = np.array([2.0 - half[0], -0.5 * half[1], on_wall[2]])  # where the MJCF has it

        def pixel(shot: np.ndarray, point: np.ndarray) -> np.ndarray:
            u, v = project(camera, point)
            scale = shot.shape[1] / camera.image_width
            row, col = int(v * scale), int(u * scale)
            assert 3 <= row < shot.shape[0] - 3 and 3 <= col < shot.shape[1] - 3, (
                f"{point} projects off the canvas ({u:.0f}, {v:.0f})"
            )
            return shot[row - 3 : row + 4, col - 3 : col + 4].reshape(-1, 3).mean(axis=0)

        deadline = time.perf_counter() + DRAW_DEADLINE_S
        while True:
            time.sleep(1.0)
            shot = np.asarray(
                Image.open(io.BytesIO(canvas.screenshot())).convert("RGB"), dtype=float
            )
            wall_rgb, background = pixel(shot, on_wall), shot[5:15, 5:15].reshape(-1, 3).mean(0)
            if np.abs(wall_rgb - background).max() > 25 or time.perf_counter() > deadline:
                break
        assert np.abs(wall_rgb - background).max() > 25, (
            f"the wall should be drawn at x = {on_wall[0]:.2f} m: pixel {wall_rgb.round()} "
            f"against the background {background.round()}"
        )
        try:
            stale = pixel(shot, in_mjcf)
        except AssertionError:
            return  # x = 2 m is off the canvas: nothing drawn there can be seen either
        assert np.abs(stale - background).max() < 25, (
            f"nothing should be drawn where the MJCF had the wall: pixel {stale.round()}"
        )
    finally:
        context.close()
        lab_server.stop()


def test_a_lab_with_a_token_opens_from_its_link_and_keeps_the_token_in_the_address(
    browser,
) -> None:
    from lessons import LESSONS

    token = "browser-test-token-0123456789"
    lab_server = LabServer({"pid_terms": LESSONS["pid_terms"]}, "pid_terms", port=0, token=token)
    context = new_context(browser)
    page = context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    try:
        assert page.goto(lab_server.url).status == 200
        page.get_by_text(LESSONS["pid_terms"].title, exact=False).first.wait_for(
            timeout=PAGE_WAIT_S * 1000
        )
        wait_until(lambda: latest_session(lab_server) is not None, PAGE_WAIT_S, "a session")
        wait_until(lambda: "lesson=pid_terms" in page.url, PAGE_WAIT_S, "the setup's address")
        assert f"token={token}" in page.url, f"a reload must still open the lab: {page.url}"
        cookies = {c["name"]: c for c in context.cookies()}
        cookie = cookies[f"robot_lab_token_{lab_server.port}"]
        assert cookie["value"] == token and cookie["httpOnly"] and cookie["sameSite"] == "Strict"
        assert not errors, errors
        other = new_context(browser).new_page()
        bare = f"http://127.0.0.1:{lab_server.port}/"
        assert other.goto(bare).status == 403, "without the link's token: refused"
        other.context.close()
    finally:
        context.close()
        lab_server.stop()
