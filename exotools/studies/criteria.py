"""What the paper's claims are judged by (studies/claims.toml's [criteria]), read from that one
file by every table, figure and verdict that shows a band or a settling time."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Annotated

from exotools import paths
from exotools.typed_config import Range, build, read_toml, require

#: the paper's claims and the criteria they are judged by, fixed before the runs
CLAIMS_FILE = paths.REPO_ROOT / "studies" / "claims.toml"

_Positive = Annotated[float, Range(0.0, None, open_low=True)]


@dataclass(frozen=True)
class Criteria:
    """[criteria]: the speed band (m/s), the settling time after the forward regulator's
    switch-on (s), and the share of the baseline's error a regulator must come under."""

    band_m_s: _Positive
    settle_within_s: _Positive
    improvement: _Positive


@lru_cache(maxsize=1)
def paper_criteria() -> Criteria:
    """The [criteria] of CLAIMS_FILE (the whole file is checked where its claims are judged,
    exotools.studies.reproduction.load_claims)."""
    raw = read_toml(CLAIMS_FILE, "claims file")
    table = raw.get("criteria") if isinstance(raw, dict) else None
    require(isinstance(table, dict), f"{CLAIMS_FILE.name}: no [criteria] table")
    return build(Criteria, table, "criteria")
