"""Belt data from published rules of thumb.

Steel-cord belts are rated ST<N/mm>: the minimum breaking strength per mm
of belt width.  The longitudinal modulus per mm of width is about 72 times
the rating (DIN 22101 practice; e.g. an ST2000 belt at 1400 mm gives EA of
about 2.0e8 N).
"""

from __future__ import annotations

from dataclasses import dataclass

MODULUS_PER_RATING = 72.0


@dataclass(frozen=True)
class SteelCordBelt:
    rating: float  # N/mm
    width: float  # m

    def __post_init__(self):
        if not (self.rating > 0 and self.width > 0):
            raise ValueError(f"belt rating and width must be > 0, got {self.rating}, {self.width}")

    @property
    def breaking_strength(self) -> float:
        """Minimum breaking strength of the whole belt, N."""
        return self.rating * self.width * 1e3

    @property
    def EA(self) -> float:
        """Axial stiffness per unit strain, N."""
        return MODULUS_PER_RATING * self.breaking_strength
