"""The base of every recipe block and the field types the blocks share.

Every block of :mod:`glasstwin.recipe.model` and :mod:`glasstwin.recipe.settings` derives from
:class:`Strict`, so that all of them reject unknown keys and non-finite numbers alike.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

PositiveFloat = Annotated[float, Field(gt=0)]


class Strict(BaseModel):
    """Base for every recipe block: unknown keys are errors, so typos never pass silently."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True, allow_inf_nan=False)
