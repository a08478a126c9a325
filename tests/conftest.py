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
ROOT = Path(__file__).resolve().parents[1]
LAYOUTS = sorted((ROOT / "layouts").glob("*.yaml"))


@pytest.fixture(scope="session")
def layouts() -> list[Path]:
    return LAYOUTS


def recipe_text(text: str):
    from glasstwin.recipe.loading import parse_recipe_text

    return parse_recipe_text(text)[0]
