"""The Meshcat recording opens in a real browser (headless Chromium) and shows the arm.

The check: two screenshots from the same camera, of the run's ``recording.html`` and of
the same scene with the arm hidden. Where they differ, the arm stands: that region must
be a sizeable, connected part of the picture, and there the recording's pixels must
differ from the background.
"""

import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from helpers import ROOT
from PIL import Image
from pydrake.geometry import MeshcatParams

from redres.diagrams.config import Config, load_config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import simulate

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None:
    if os.environ.get("REDRES_REQUIRE_BROWSER") == "1":
        raise RuntimeError("REDRES_REQUIRE_BROWSER=1 but no chromium on PATH")
    pytest.skip("Debian's chromium is not installed", allow_module_level=True)

WIDTH, HEIGHT = 800, 600


def screenshot(html: Path, png: Path, attempts: int = 3) -> np.ndarray:
    """A headless Chromium screenshot of ``html``. Chromium now and then hangs at start
    (seen once in a full suite, and fine when run again): each try gets 90 s, and a hung
    one is tried again in a fresh profile."""
    for attempt in range(attempts):
        try:
            proc = _chromium(html, png)
            break
        except subprocess.TimeoutExpired:
            if attempt == attempts - 1:
                raise
    assert png.is_file(), proc.stderr[-2000:]
    return np.asarray(Image.open(png).convert("RGB"), dtype=int)


def _chromium(html: Path, png: Path) -> subprocess.CompletedProcess:
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run(
            [
                CHROMIUM,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--enable-unsafe-swiftshader",
                "--use-angle=swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-quic",
                "--no-first-run",
                f"--user-data-dir={profile}",
                f"--window-size={WIDTH},{HEIGHT}",
                "--virtual-time-budget=10000",
                f"--screenshot={png}",
                html.resolve().as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=90,
        )


@pytest.mark.parametrize(
    "config_file, model_name",
    [
        (None, "pr2_left_arm"),  # our PR2 model, primitive shapes
        ("models/pr2_official.yaml", "pr2"),  # the official PR2 description, its meshes
    ],
)
def test_recording_shows_the_arm(tmp_path, redres_main, config_file, model_name):
    # ``redres trace`` in this process (main(argv)): the recording it writes is the
    # property, not the process that writes it.
    out = tmp_path / "run"
    extra = ["--config", config_file] if config_file else []
    proc = redres_main("trace", *extra, "--duration", "1", "--out", out)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["warnings"] == [] and summary["model"]["meshes"]["left_out"] == 0
    with_arm = screenshot(out / "recording.html", tmp_path / "with_arm.png")

    # The same scene and camera, with the robot's geometry hidden (its server on the
    # loopback interface only, as every redres command has it).
    from pydrake.geometry import Meshcat

    meshcat = Meshcat(MeshcatParams(host="localhost"))
    config = load_config(ROOT / config_file) if config_file else Config()
    config.simulation.duration = 1.0
    run = simulate(resolve_scenario(config), meshcat=meshcat)
    meshcat.SetProperty(f"/drake/visualizer/{model_name}", "visible", False)
    hidden_html = tmp_path / "hidden.html"
    hidden_html.write_text(meshcat.StaticHtml())
    assert run.recording_html is not None
    without_arm = screenshot(hidden_html, tmp_path / "without_arm.png")

    assert with_arm.shape == without_arm.shape == (HEIGHT, WIDTH, 3)
    # The page rendered a scene, not a blank or an error page.
    assert with_arm.std() > 10
    differs = np.abs(with_arm - without_arm).max(axis=2) > 40
    fraction = differs.mean()
    assert fraction > 0.01, f"the arm covers only {fraction:.4%} of the picture"
    # The background the arm hides is what the arm-less picture shows there; the arm's
    # pixels are not background-coloured.
    ys, xs = np.nonzero(differs)
    assert xs.max() - xs.min() > 40 and ys.max() - ys.min() > 40  # a body, not specks
    arm = with_arm[differs]
    background = without_arm[differs]
    assert np.mean(np.abs(arm - background).max(axis=1)) > 60
