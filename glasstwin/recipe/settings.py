"""The recipe's run settings: the reward terms (``rewards:``) and the simulation settings (``physics:``).

These blocks say how a cell is scored and simulated, not what the cell is; :class:`glasstwin.recipe.model.Recipe`
holds one of each.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from glasstwin.recipe.base import Strict


class Rewards(Strict):
    """Reward terms, defaults from the paper's reward table."""

    delivered: float = Field(4.0, description="Processed glass arrives at the unloader.")
    time_penalty_per_s: float = Field(-0.01, description="Charged per simulated second, so that the return measures throughput.")
    dropped: float = Field(-1.0, description="Glass dropped (it left the hand and the pins and fell).")
    broken: float = Field(
        -1.0,
        description="Glass broken (by any cause: a contact force, or with the bending model a stress above glass.strength_mpa).",
    )
    unprocessed: float = Field(-1.0, description="Glass arrives at the unloader without all its process steps.")
    overdue: float = Field(-1.0, description="A processed glass scrapped for waiting past its chamber's max_wait_s.")
    fault_scrapped: float = Field(
        0.0, description="A glass scrapped by a fault of its chamber (on_fault: scrap); 0 by default: no policy foresees a fault."
    )
    invalid_action: float = Field(
        -0.1, description="An action that cannot be carried out (only reachable when the mask is ignored)."
    )


class Physics(Strict):
    """Simulation settings. The defaults hold a 0.5 mm glass on pins without drift or warnings."""

    timestep_s: Annotated[float, Field(gt=0, le=0.02)] = Field(
        0.005,
        description="Physics substep in s. 0.005 holds glass on a turning hand without rattle; 0.01 runs "
        "about 1.6 x faster, but the glass rattles against the guide pins and some layouts report "
        "slips that are not there (docs/benchmarks.md).",
    )
    solver: Literal["Newton", "CG", "PGS"] = Field("Newton", description="MuJoCo constraint solver.")
    iterations: Annotated[int, Field(ge=1, le=1000)] = Field(50, description="Solver iterations.")
    cone: Literal["elliptic", "pyramidal"] = Field(
        "elliptic", description="Friction cone; elliptic gives true normal forces for break detection."
    )
    impratio: Annotated[float, Field(ge=1)] = Field(
        10.0, description="Friction-to-normal impedance ratio; higher holds static friction more firmly."
    )
    noslip_iterations: Annotated[int, Field(ge=0, le=100)] = Field(
        0,
        description="MuJoCo no-slip post-solver passes (measured: no effect on glass creep on a turning hand).",
    )
    sleep: bool = Field(True, description="Freeze resting bodies (MuJoCo sleeping islands) to save time.")
    grip: Literal["stick_slip", "contact"] = Field(
        "stick_slip",
        description="How a hand holds its glass. 'stick_slip': while the force the glass needs stays below "
        "glass.friction times the normal force, a weld holds it on the pads with no creep; at the substep the "
        "demand exceeds that, the weld lets go and contact physics takes over (slip, pin impact, break, drop). "
        "'contact': friction contacts only, which creep a few mm per turn at any friction "
        "(docs/benchmarks.md, friction table).",
    )
