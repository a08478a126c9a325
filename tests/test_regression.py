"""Every shipped layout under every scripted dispatcher behaves as the stored fingerprints say.

The fingerprints (``tests/data/regression.json.gz``, made by ``python -m tests.regression --write``) hold a
digest of each run's whole event log and its glass counters, on the physics engine and on the timed engine
(under the calibration stored beside them). A change to the cell model that moves one event of one run on
one layout fails here; a change meant to alter behaviour writes the fingerprints anew, in its own commit.
"""

import pytest

from tests import regression

BASELINE = regression.load()


@pytest.mark.parametrize("layout", sorted(BASELINE))
def test_timed_runs_match_the_fingerprints(layout):
    path = regression.ROOT / "layouts" / f"{layout}.yaml"
    got = regression.measure_engine(path, "timed", BASELINE[layout]["calibration"])
    assert got == BASELINE[layout]["timed"]


# Physics runs cost 15 to 50 s a layout: the default layout and one with a chamber behaviour run in make test,
# every layout under -m slow.
FAST_PHYSICS = ("extension", "cleaning")


@pytest.mark.parametrize(
    "layout", [name if name in FAST_PHYSICS else pytest.param(name, marks=pytest.mark.slow) for name in sorted(BASELINE)]
)
def test_physics_runs_match_the_fingerprints(layout):
    path = regression.ROOT / "layouts" / f"{layout}.yaml"
    got = regression.measure_engine(path, "physics")
    assert got == BASELINE[layout]["physics"]
