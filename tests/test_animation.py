"""Fig. 18 animations: the Meshcat StaticHtml page plays offline and draws the robot."""

import base64
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from rspm_drake.reports.animation import MOTIONS, main, record_animation, simulate

# the browser: on PATH (Debian's chromium, chromium-browser, Chrome), else the snap's
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
CHROMIUM = next(
    (Path(found) for found in map(shutil.which, CHROMIUM_NAMES) if found),
    Path("/snap/bin/chromium"),
)
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-logging=stderr",
    "--v=0",
)
needs_chromium = pytest.mark.skipif(
    not CHROMIUM.exists(),
    reason=f"headless Chromium (one of {CHROMIUM_NAMES} on PATH, or the snap) is not installed",
)


@pytest.fixture(scope="module")
def animation(tmp_path_factory):
    """A 0.6 s dorsiflexion recording (the shortened version of the Fig. 18 run)."""
    path = tmp_path_factory.mktemp("animation") / "fig18_dorsiflexion.html"
    written, run = record_animation("dorsiflexion", path, duration_s=0.6)
    return written, run


def screenshot(page: Path, tmp_path: Path, size=(900, 700)) -> tuple[np.ndarray, str]:
    """Render ``page`` in headless Chromium; returns the RGB image (H, W, 3) and its log.

    ``--timeout`` (real milliseconds) lets the page's scripts (three.js, the animation
    player) run before the screenshot. ``--virtual-time-budget`` was tried first: on this
    Chromium (156) it hung now and then (about one run in four, with the page already drawn),
    so it is not used.
    """
    png = tmp_path / f"{page.stem}.png"
    for attempt in range(2):  # one retry if Chromium itself hangs
        profile = tmp_path / f"profile_{page.stem}_{attempt}"
        command = [
            str(CHROMIUM),
            *CHROMIUM_FLAGS,
            f"--user-data-dir={profile}",
            f"--screenshot={png}",
            f"--window-size={size[0]},{size[1]}",
            "--timeout=4000",
            page.resolve().as_uri(),
        ]
        try:
            result = subprocess.run(command, capture_output=True, text=True, timeout=60)
        except subprocess.TimeoutExpired:
            continue
        finally:
            shutil.rmtree(profile, ignore_errors=True)
        assert png.exists(), f"chromium wrote no screenshot: {result.stderr[-2000:]}"
        return imread(png)[..., :3], result.stderr
    pytest.fail(f"headless Chromium did not finish in 60 s, twice: {' '.join(command)}")


def script_errors(log: str) -> list[str]:
    return [line for line in log.splitlines() if re.search(r"Uncaught|SyntaxError", line)]


def coloured_pixels(image: np.ndarray) -> int:
    """Pixels with a saturated colour: the links (orange, green, blue) and the foot."""
    return int(((image.max(axis=2) - image.min(axis=2)) > 0.25).sum())


def test_the_page_is_self_contained_and_holds_the_recorded_mechanism(animation):
    path, _ = animation
    html = path.read_text()
    assert len(html) > 100_000
    # Every script is inline: the page plays offline.
    assert not re.search(r"<script[^>]*\bsrc=", html)
    assert not re.search(r"<link[^>]*\bhref=\"https?:", html)
    # The scene is a list of msgpack'd Meshcat commands in data: URLs. The mechanism's bodies
    # and the foot are in it, and so is the recorded animation of their poses.
    commands = [base64.b64decode(blob) for blob in re.findall(r"base64,([A-Za-z0-9+/=]+)", html)]
    scene = b"".join(commands)
    for name in (b"proximal_1", b"distal_3", b"/mp", b"/foot"):
        assert name in scene, name
    animations = [c for c in commands if b"set_animation" in c]
    assert len(animations) == 1
    # 0.6 s at 64 frames/s for ~9 bodies: tens of kB of keyframes, not an empty clip.
    assert len(animations[0]) > 20_000


def test_the_recorded_run_tracks_the_motion_with_the_loops_closed(animation):
    _, run = animation
    assert run.t[-1] == pytest.approx(0.6)
    assert np.degrees(np.abs(run.x_d).max()) > 0.1  # the motion has started
    assert run.max_error_deg < 1.0
    assert run.max_loop_error_m < 10e-6


def test_both_fig18_motions_move_their_own_axis():
    for name, axis in (("dorsiflexion", 0), ("inversion", 1)):
        run = simulate(name, duration_s=1.5, foot=False)
        peak = np.abs(run.x).max(axis=0)
        assert peak[axis] > 5.0 * np.delete(peak, axis).max(), (name, np.degrees(peak))
        assert MOTIONS[name].axis == axis


def test_existing_files_are_not_overwritten(tmp_path):
    target = tmp_path / "fig18_inversion.html"
    target.write_text("keep me")
    with pytest.raises(FileExistsError, match="exists"):
        record_animation("inversion", target, duration_s=0.1)
    assert target.read_text() == "keep me"
    assert main(["--out", str(tmp_path), "--motion", "inversion", "--duration", "0.1"]) == 2
    assert target.read_text() == "keep me"


def test_bad_motion_and_controller_are_refused():
    with pytest.raises(ValueError, match="motion"):
        simulate("cartwheel", duration_s=0.1)
    with pytest.raises(ValueError, match="controller"):
        simulate("inversion", duration_s=0.1, controller="pid")
    with pytest.raises(ValueError, match="duration_s"):
        simulate("inversion", duration_s=0.0)


@needs_chromium
def test_headless_chromium_draws_the_robot_without_script_errors(animation, tmp_path):
    path, _ = animation
    image, log = screenshot(path, tmp_path)
    assert image.std() > 0.02, "the page is blank"
    assert coloured_pixels(image) > 500, "no link or foot was drawn"
    assert script_errors(log) == []
    # The checks can fail: a page with no robot and a broken script is caught by both.
    control = tmp_path / "control.html"
    control.write_text(
        "<html><body style='background:#888'>"
        "<script>throw new Error('deliberate');</script></body></html>"
    )
    control_image, control_log = screenshot(control, tmp_path)
    assert coloured_pixels(control_image) == 0
    assert script_errors(control_log) != []
