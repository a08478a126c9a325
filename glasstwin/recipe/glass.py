"""The glass sheet of a recipe: its size (or a mother-glass generation), thickness, material, strength and mass.

The material defaults are those of an alkali-free display glass (the EAGLE XG family, the mainstream substrate
for LCD and OLED backplanes): density 2.38 g/cm^3 from its datasheet, Young's modulus 73.6 GPa and Poisson's
ratio 0.23 as commonly quoted for it (check the datasheet of the glass you run). Glass fails from flaws, so its
strength is a property of its handling history: by linear elastic fracture mechanics a surface flaw of depth a
fails at K_IC / (1.12 sqrt(pi a)), with a fracture toughness K_IC of about 0.7 MPa m^0.5, which gives 79 MPa for
a 20 um flaw and 35 MPa for a 100 um edge chip (docs/physics.md).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, field_validator, model_validator

from glasstwin.recipe.base import PositiveFloat, Strict

# Mother-glass generations: [width, length] in mm (width across the hand, length along it).
GENERATIONS_MM: dict[float, tuple[float, float]] = {
    4.5: (730.0, 920.0),
    6.0: (1500.0, 1850.0),
    8.5: (2200.0, 2500.0),
    10.5: (2940.0, 3370.0),
}
DEFAULT_SIZE_MM = (1000.0, 1000.0)  # the paper's sheet
MASS_WARNING_FACTOR = 2.0
BENDING_FROM_GENERATION = 8.5  # the smallest generation whose sheet bends by default (glass.model)
FLAW_GEOMETRY_FACTOR = 1.12  # a shallow surface flaw


class Glass(Strict):
    """The glass sheet carried through the cell."""

    generation: float | None = Field(
        None,
        description="Mother-glass generation: 4.5 (730 x 920 mm), 6 (1500 x 1850), 8.5 (2200 x 2500) or 10.5 "
        "(2940 x 3370). Sets size_mm where it is not given (and so the mass).",
    )
    size_mm: tuple[PositiveFloat, PositiveFloat] | None = Field(
        None,
        description="[width, length] in mm. Width lies across the hand, length along its extension. Default: the "
        "generation's size, else 1000 x 1000 (the paper's sheet).",
    )
    thickness_mm: PositiveFloat = Field(0.5, description="Sheet thickness in mm (display glass runs 0.4 to 0.7 mm).")
    density_kg_m3: PositiveFloat = Field(
        2380.0, description="Density in kg/m^3 (alkali-free display glass, EAGLE XG datasheet: 2.38 g/cm^3)."
    )
    youngs_modulus_gpa: PositiveFloat = Field(
        73.6, description="Young's modulus in GPa (73.6 is the value commonly quoted for alkali-free display glass)."
    )
    poisson: float = Field(0.23, gt=0.0, lt=0.5, description="Poisson's ratio (0.23 for alkali-free display glass).")
    fracture_toughness_mpa_sqrt_m: PositiveFloat = Field(
        0.7, description="Fracture toughness K_IC in MPa m^0.5 (about 0.7 for display glass)."
    )
    flaw_depth_um: PositiveFloat = Field(
        20.0,
        description="Depth in um of the worst surface flaw handling has left; with the toughness it sets the strength "
        "(20 um: 79 MPa; a 100 um edge chip: 35 MPa).",
    )
    strength_mpa: PositiveFloat | None = Field(
        None,
        description="Stress in MPa at which the sheet breaks (the bending model: by bending, by contact stress at a pad "
        "or pin, or on a slot valve's lip). Default: from the flaw, K_IC / (1.12 sqrt(pi a)).",
    )
    mass_kg: PositiveFloat | None = Field(
        None,
        description="Sheet mass in kg. Default: size x thickness x density (1000 x 1000 x 0.5 mm: 1.19 kg); a given mass "
        "that differs from that by more than a factor of two is warned about.",
    )
    friction: PositiveFloat = Field(
        0.6,
        description="Coefficient of friction between glass and the pads and pins (the paper used 0.6).",
    )
    break_force_n: PositiveFloat = Field(
        60.0,
        description="Contact force in N on the glass from any single contact of the rigid plate above which it breaks "
        "(both models: with the bending model, the stress at the pads and pins decides too).",
    )

    model: Literal["rigid", "bending"] | None = Field(
        None,
        description="How the sheet behaves in a physics run: 'rigid' (a rigid plate on its pads and pins) or 'bending' "
        "(the rigid plate carries the sheet's bending modes on its fork and pins: sag, ringing after a lift or a "
        "hand-over, settling before a move, bending stress; docs/physics.md). Default: 'bending' from generation 8.5, "
        "else 'rigid'.",
    )
    damping_ratio: float = Field(
        0.03,
        gt=0.0,
        lt=1.0,
        description="Fraction of critical damping of the sheet's bending modes (air and material). An assumption: 0.03 "
        "is in the range reported for thin panels in air; measure it on your sheet (the decay of its ringing).",
    )
    settle_mm: PositiveFloat = Field(
        1.0,
        description="Ringing amplitude in mm below which a sheet counts as settled on its fork (bending model): a get "
        "retracts and a put sets the sheet down only below it.",
    )

    @field_validator("generation")
    @classmethod
    def _known_generation(cls, value: float | None) -> float | None:
        if value is not None and value not in GENERATIONS_MM:
            raise ValueError(f"generation {value:g} is not one of {', '.join(f'{g:g}' for g in GENERATIONS_MM)}")
        return value

    @model_validator(mode="after")
    def _fill_from_generation_and_material(self) -> Glass:
        if self.size_mm is None:
            self.size_mm = GENERATIONS_MM[self.generation] if self.generation is not None else DEFAULT_SIZE_MM
        if self.mass_kg is None:
            self.mass_kg = round(self.sheet_mass_kg, 4)
        if self.strength_mpa is None:
            self.strength_mpa = round(self.flaw_strength_mpa, 2)
        if self.model is None:
            large = self.generation is not None and self.generation >= BENDING_FROM_GENERATION
            self.model = "bending" if large else "rigid"
        return self

    @property
    def sheet_mass_kg(self) -> float:
        """The mass its size, thickness and density give."""
        w, length = self.size_mm or DEFAULT_SIZE_MM
        return w * length * self.thickness_mm * 1e-9 * self.density_kg_m3

    @property
    def flaw_strength_mpa(self) -> float:
        """The stress at which its worst flaw grows: K_IC / (1.12 sqrt(pi a))."""
        return self.fracture_toughness_mpa_sqrt_m / (FLAW_GEOMETRY_FACTOR * math.sqrt(math.pi * self.flaw_depth_um * 1e-6))


def glass_warnings(glass: Glass) -> list[str]:
    """One line where the given mass and what size, thickness and density give differ by more than a factor of two."""
    expected = glass.sheet_mass_kg
    ratio = glass.mass_kg / expected
    if 1.0 / MASS_WARNING_FACTOR <= ratio <= MASS_WARNING_FACTOR:
        return []
    w, length = glass.size_mm
    return [
        f"glass.mass_kg = {glass.mass_kg:g} is {ratio:.3g} x the mass of a {w:g} x {length:g} x {glass.thickness_mm:g} mm "
        f"sheet of {glass.density_kg_m3:g} kg/m^3 ({expected:.3g} kg): check mass_kg, thickness_mm or density_kg_m3"
    ]
