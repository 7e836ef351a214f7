"""The hybrid walking cycle: four domains in a directed cycle, and their transitions."""

from __future__ import annotations

from dataclasses import dataclass

from exotools.constants import SIDES
from exotools.gait.gait_types import DOMAIN_NAMES, DOMAIN_STANCE


@dataclass(frozen=True)
class CycleDomain:
    """One domain of the cycle: which soles are on the ground."""

    name: str
    stance: tuple[str, ...]

    @property
    def single(self) -> bool:
        """True for a single-support domain."""
        return len(self.stance) == 1

    @property
    def swing(self) -> str | None:
        """The swinging side in single support."""
        return next(s for s in SIDES if s not in self.stance) if self.single else None


# the cycle as the gait library file defines it
CYCLE = tuple(
    CycleDomain(name, stance) for name, stance in zip(DOMAIN_NAMES, DOMAIN_STANCE, strict=True)
)


def transition(index: int) -> tuple[str, str]:
    """('impact', side) or ('liftoff', side) for the switch out of domain `index`."""
    here, nxt = CYCLE[index], CYCLE[(index + 1) % len(CYCLE)]
    new = set(nxt.stance) - set(here.stance)
    if new:
        return "impact", new.pop()
    return "liftoff", (set(here.stance) - set(nxt.stance)).pop()
