import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
# The timed engine's calibrations: measured within the test session, not read from a user's cache; the
# workers of one parallel run (pytest -n) share one folder, so each calibration is measured once.
_run = os.environ.get("PYTEST_XDIST_TESTRUNUID")
if _run:
    _cache = Path(tempfile.gettempdir()) / f"glasstwin-test-cache-{_run}"
else:
    _cache = Path(tempfile.mkdtemp(prefix="glasstwin-test-cache-"))
os.environ.setdefault("GLASSTWIN_CACHE", str(_cache))
# 0.1 simulated hours per dispatcher instead of 0.25: a steady cycle repeats its motions within minutes, so
# the scripted runs the tests replay are still measured whole (test_engines checks it), at 40 % of the time.
os.environ.setdefault("GLASSTWIN_CALIBRATION_HOURS", "0.1")
ROOT = Path(__file__).resolve().parents[1]
LAYOUTS = sorted((ROOT / "layouts").glob("*.yaml"))
# The Gen 8.5 and 10.5 sheets rest on 30 to 48 pads and pins: their physics runs cost seconds per simulated minute
# and build the sheet's bending model first (10 to 20 s), so the tests that run every layout on the physics engine
# (the ceiling's check too: it times the motion there) run these under -m slow.
LARGE_GLASS = ("gen85", "gen105")


@pytest.fixture(scope="session")
def layouts() -> list[Path]:
    return LAYOUTS


def recipe_text(text: str):
    from glasstwin.scene.loading import parse_recipe_text

    return parse_recipe_text(text)[0]
