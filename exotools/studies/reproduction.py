"""The paper's claims judged on committed study results, and docs/reproduction.md's generated parts.

A claims file (`studies/claims.toml`) fixes the criteria (`[criteria]`: the speed band, the
settling time, the improvement a comparative claim needs) before the runs, and lists each claim
of the paper's section IV: its words (`paper`), the study and the cases (rows of the study's
seeds table) that test it, what the paper says happens (`expect`) and, for the claims that
compare, the case they compare with (`baseline_cases`, one per case, in the same study, run on
the same seeds). Every speed is a stride average (two consecutive steps):

- `misses`: the run walks, its error (target minus the mean of its last 10 steps) outside the
  band;
- `brings_to_target`: the run walks, its error inside the band and settled (every later stride
  average inside it) within `settle_within_s` of the forward regulator's switch-on, and its
  |error| at most `improvement` times the baseline run's of the same seed (or that one fell);
- `fails`: the run falls;
- `keeps_error`: the run walks with its error outside the band, where the baseline run of the
  same seed (the other regulator) walks inside it;
- `rms_below_baseline`: the run walks, with a smaller RMS of its stride averages' error after the
  switch-on than the baseline run of the same seed (or that one fell).

A claim is *reproduced* when every run does what the paper says, *partly (n of m)* when some do,
*not reproduced* when none do. `write_page` rewrites the marked blocks of the page from the
published folders (exotools.studies.publishing), refusing one that is not what was published.
"""

from __future__ import annotations

import dataclasses
import math
import re
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np

from exotools.atomic import atomic_write_text
from exotools.errors import ExotoolsError
from exotools.safe_read import read_regular
from exotools.studies.claim_figures import write_claim_figures
from exotools.studies.criteria import Criteria, paper_criteria
from exotools.studies.publishing import MAX_PAGE_BYTES, check_published
from exotools.studies.running import load_results
from exotools.studies.tables import (
    figure_files,
    groups,
    settle_time,
    stride_averages,
    stride_rms,
)
from exotools.typed_config import Range, load, require

Expectation = Literal["misses", "brings_to_target", "fails", "keeps_error", "rms_below_baseline"]
EXPECTATIONS: tuple[str, ...] = typing.get_args(Expectation)
#: the expectations judged against a baseline run of the same seed
COMPARATIVE = ("brings_to_target", "keeps_error", "rms_below_baseline")


_Positive = Annotated[float, Range(0.0, None, open_low=True)]


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and the cases that test it ([[claim]])."""

    text: str
    study: str
    cases: tuple[str, ...]
    expect: Expectation
    paper: str = ""
    reason: str = ""
    reason_paper_ground: str = ""
    reason_paper_ground_clock: str = ""
    reason_robust: str = ""
    baseline_cases: tuple[str, ...] = ()

    def check(self, where: str) -> None:
        """At least one case; a comparative claim has one baseline case per case."""
        require(bool(self.cases), f"{where}.cases must be a non-empty list of case names")
        require(
            self.expect not in COMPARATIVE or len(self.baseline_cases) == len(self.cases),
            f"{where}: {self.expect} needs one baseline case per case",
        )


@dataclass(frozen=True)
class ClaimsFile:
    """A claims file, typed: the studies in page order, the criteria, the claims."""

    studies: tuple[str, ...]
    criteria: Criteria
    claim: tuple[Claim, ...] = ()

    def check(self, where: str) -> None:
        """At least one claim, each of a listed study."""
        require(bool(self.claim), "no [[claim]] tables")
        for claim in self.claim:
            require(
                claim.study in self.studies,
                f"claim {claim.text!r}: study {claim.study!r} is not listed in studies",
            )


def load_claims(path: str | Path) -> tuple[list[str], list[Claim], Criteria]:
    """(the studies, in page order; the claims; the criteria) of a claims file; errors name
    the file, the claim and the key."""
    typed = load(ClaimsFile, path, "claims file")
    return list(typed.studies), list(typed.claim), typed.criteria


def _runs_of(records: list[dict], case: str) -> list[dict]:
    return [r for r in records if r["case"].get("group", r["case"]["name"]) == case]


def _walked(run: dict) -> bool:
    return bool(run["ok"]) and not run["summary"]["fell"]


def _error(run: dict) -> float | None:
    """Target minus the mean of the last 10 steps (5 strides); None when the run fell."""
    if not _walked(run):
        return None
    error = run["summary"].get("steady_state_error")
    return float(error) if error is not None and math.isfinite(error) else None


def switch_on_s() -> float:
    """The forward regulator's switch-on time in the shipped gains (the paper's 20 s): where a
    comparison starts for runs that have no forward regulator."""
    from controllers.config import load_gains

    return load_gains().foot_placement.forward_on_at_s


def stride_rms_after(run: dict, after: float | None = None) -> float | None:
    """RMS of the stride averages' error after `after` (by default, the switch-on); None when
    the run fell or has none."""
    if not _walked(run):
        return None
    after = switch_on_s() if after is None else after
    return stride_rms(run["t_step"], run["v_step"], run["case"]["velocity"], after)


def _settled(run: dict, criteria: Criteria) -> bool:
    on = run["summary"].get("regulator_on_at_s")
    if on is None:
        return False
    t, v = stride_averages(run["t_step"], run["v_step"])
    settle = settle_time(t, v, run["case"]["velocity"], on, criteria.band_m_s)
    return settle is not None and settle <= criteria.settle_within_s


def run_meets(run: dict, claim: Claim, criteria: Criteria, baseline: dict | None = None) -> bool:
    """Does one run do what the claim says (against the baseline run of its seed)?"""
    band = criteria.band_m_s
    if claim.expect == "fails":
        return bool(run["ok"]) and bool(run["summary"]["fell"])
    error = _error(run)
    if error is None:
        return False
    if claim.expect == "misses":
        return abs(error) > band
    if claim.expect == "keeps_error":
        other = _error(baseline) if baseline is not None else None
        return abs(error) > band and other is not None and abs(other) <= band
    if claim.expect == "rms_below_baseline":
        own = stride_rms_after(run)
        other = stride_rms_after(baseline) if baseline is not None else None
        return own is not None and (other is None or own < other)
    # brings_to_target
    if abs(error) > band or not _settled(run, criteria):
        return False
    other = _error(baseline) if baseline is not None else None
    return other is None or abs(error) <= criteria.improvement * abs(other)


def criterion_text(claim: Claim, criteria: Criteria) -> str:
    """The claim's criterion in words, with its numbers."""
    band, base = f"{criteria.band_m_s:g} m/s", " of the same seed"
    other = f" ({', '.join(claim.baseline_cases)})" if claim.baseline_cases else ""
    return {
        "misses": f"walks 50 s, stride-averaged error outside ±{band}",
        "brings_to_target": (
            f"walks, stride-averaged error within ±{band}, settled within "
            f"{criteria.settle_within_s:g} s of the switch-on, and at most "
            f"{criteria.improvement:g}× the error of the run without it{base}{other}"
        ),
        "fails": "falls",
        "keeps_error": (
            f"walks with a stride-averaged error outside ±{band} that the other regulator{base} "
            f"brings inside{other}"
        ),
        "rms_below_baseline": (
            f"walks, RMS of the stride averages' error after {switch_on_s():g} s below the run "
            f"without it{base}{other}"
        ),
    }[claim.expect]


def _spread(values: list[float], fmt: str) -> str:
    if len(values) == 1:
        return format(values[0], fmt)
    half = (max(values) - min(values)) / 2
    return f"{format(float(np.mean(values)), fmt)} ± {half:.4f}"


def _case_figures(runs: list[dict], rms: bool = False) -> str:
    """`n/N walk; error (or RMS) mean ± half-range; fell at` for one case over its seeds."""
    walked = [r for r in runs if _walked(r)]
    text = f"{len(walked)}/{len(runs)} walk"
    values = [x for x in map(stride_rms_after if rms else _error, walked) if x is not None]
    if values:
        text += (
            f", {'RMS after 20 s' if rms else 'error'} {_spread(values, '.4f' if rms else '+.4f')}"
        )
    falls = [r["summary"]["fell_at_s"] for r in runs if r["ok"] and r["summary"]["fell"]]
    if falls:
        span = (
            f"{min(falls):.1f}"
            if min(falls) == max(falls)
            else f"{min(falls):.1f}–{max(falls):.1f}"
        )
        text += f", fell at {span} s"
    return text


def judge(claim: Claim, records: list[dict], criteria: Criteria | None = None) -> tuple[str, str]:
    """(our figures, verdict) of one claim on its study's records."""
    criteria = criteria or paper_criteria()
    parts, met, total = [], 0, 0
    for i, case in enumerate(claim.cases):
        runs = _runs_of(records, case)
        if not runs:
            raise ExotoolsError(f"claim {claim.text!r}: no runs of case {case!r} in {claim.study}")
        base_by_seed: dict = {}
        if claim.baseline_cases:
            base = _runs_of(records, claim.baseline_cases[i])
            if not base:
                raise ExotoolsError(
                    f"claim {claim.text!r}: no runs of baseline case {claim.baseline_cases[i]!r}"
                )
            base_by_seed = {r["case"].get("seed"): r for r in base}
        rms = claim.expect == "rms_below_baseline"
        meets = [
            run_meets(r, claim, criteria, base_by_seed.get(r["case"].get("seed"))) for r in runs
        ]
        met, total = met + sum(meets), total + len(meets)
        text = f"{case}: {_case_figures(runs, rms)}"
        if claim.baseline_cases:
            text += f" (against {claim.baseline_cases[i]}: {_case_figures(base, rms)})"
        parts.append(text)
    if met == total:
        verdict = f"reproduced ({met} of {total})"
    else:
        verdict = f"partly ({met} of {total})" if met else f"not reproduced (0 of {total})"
    return "; ".join(parts), verdict


#: the setups the claims are judged on: the suffix of their studies' names
#: (exotools.studies.study_file.PLANT_SUFFIX, then SWITCHING, or GAITS), the page's block, the
#: claim's reason there. The last two are labelled variants, not the paper's rows: the paper's
#: ground switched by the clock, where its premise appears, and the paper's controller walking
#: the robust gaits, the project's addition
SETUPS = (
    ("", "verdicts", "reason"),
    ("_paper_ground", "verdicts_paper_ground", "reason_paper_ground"),
    ("_paper_ground_clock", "verdicts_paper_ground_clock", "reason_paper_ground_clock"),
    ("_robust", "verdicts_robust", "reason_robust"),
)


def verdict_table(
    claims: list[Claim],
    results_dir: Path,
    criteria: Criteria | None = None,
    suffix: str = "",
    reason_field: str = "reason",
) -> str:
    """The Markdown verdict table: the claim and the paper's words, the criterion, our figures
    over seeds, the verdict with its count, the measured reason; on the ground of the studies
    named with `suffix`, with the claims' `reason_field`."""
    criteria = criteria or paper_criteria()
    cache: dict[str, list[dict]] = {}
    lines = [
        "| claim | the paper's words | criterion, per run | ours, over seeds | verdict | measured reason |",
        "|---|---|---|---|---|---|",
    ]
    for claim in claims:
        words = f"“{claim.paper}”" if claim.paper else ""
        criterion = criterion_text(claim, criteria)
        study = claim.study + suffix
        if not (results_dir / study / "results.json").exists():
            lines.append(
                f"| {claim.text} | {words} | {criterion} | – | **not run yet** | "
                f"`results/{study}/` is missing |"
            )
            continue
        if study not in cache:
            cache[study] = load_results(results_dir / study)
        figures, verdict = judge(dataclasses.replace(claim, study=study), cache[study], criteria)
        reason = "" if verdict.startswith("reproduced") else getattr(claim, reason_field)
        lines.append(
            f"| {claim.text} | {words} | {criterion} | {figures} | **{verdict}** | {reason} |"
        )
    return "\n".join(lines)


#: the studies that run the paper's scenarios beside the paper rows, and what each changes
BESIDE = (
    ("extended_profile", "extended profile (the project's additions), device"),
    ("rigid_plant", "paper profile, rigid plant (the optimizer's model)"),
)


def beside_table(studies: list[str], results_dir: Path) -> str:
    """Every case of the paper's studies against the same case in each `BESIDE` study: falls,
    and the stride-averaged error over the seeds that walked."""
    columns = [(name, label) for name, label in BESIDE if (results_dir / name).exists()]
    if not columns:
        names = ", ".join(f"`results/{name}/`" for name, _ in BESIDE)
        return f"Not run yet ({names} missing)."
    beside = {name: groups(load_results(results_dir / name)) for name, _ in columns}
    header = "| case | paper profile, device | " + " | ".join(label for _, label in columns) + " |"
    lines = [header, "|---" * (2 + len(columns)) + "|"]
    seen = set()
    for study in studies:
        if not (results_dir / study / "results.json").exists():
            continue
        for case, runs in groups(load_results(results_dir / study)).items():
            if case in seen:  # the push study's no-push rows repeat the speeds study's
                continue
            seen.add(case)
            cells = [_case_figures(runs)]
            cells += [
                _case_figures(beside[name][case]) if case in beside[name] else "–"
                for name, _ in columns
            ]
            lines.append(f"| {case} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _seeds_section(results_md: str) -> str:
    """The 'Over seeds' table of a study's results.md, and what follows it, its headings moved
    below the page's study heading (### )."""
    marker = "## Over seeds"
    if marker not in results_md:
        return "\n".join(line for line in results_md.splitlines() if line.startswith("|"))
    tail = results_md.split(marker, 1)[1].strip()
    return "\n".join("##" + line if line.startswith("## ") else line for line in tail.splitlines())


def studies_section(studies: list[str], results_dir: Path, page: Path) -> str:
    """One subsection per study: its title, figures and seeds table, from results/."""
    blocks = []
    for name in studies:
        folder = results_dir / name
        if not (folder / "results.md").exists():
            blocks.append(
                f"### `{name}`\n\nNot run yet (`results/{name}/` is missing: `make reproduce` "
                "runs it)."
            )
            continue
        try:
            text = read_regular(folder / "results.md", MAX_PAGE_BYTES, "results table").decode()
        except UnicodeDecodeError as e:
            raise ExotoolsError(f"cannot read {folder / 'results.md'}: {e}") from None
        title = text.splitlines()[0].lstrip("# ").strip()
        block = [f"### {title}", ""]
        for png in figure_files(folder, text):
            rel = Path("..") / png.relative_to(page.parent.parent.resolve())
            block += [f"![{png.stem}]({rel.as_posix()})", ""]
        block += [
            _seeds_section(text),
            "",
            f"All runs: [results/{name}/results.md]({Path('..', 'results', name, 'results.md').as_posix()}).",
        ]
        blocks.append("\n".join(block))
    return "\n\n".join(blocks)


def replace_block(text: str, name: str, content: str) -> str:
    """`text` with the block between `<!-- begin NAME -->` and `<!-- end NAME -->` replaced."""
    pattern = re.compile(rf"(<!-- begin {name} -->).*?(<!-- end {name} -->)", re.S)
    if not pattern.search(text):
        raise ExotoolsError(
            f"the page has no '<!-- begin {name} -->' ... '<!-- end {name} -->' block"
        )
    return pattern.sub(lambda m: f"{m.group(1)}\n{content}\n{m.group(2)}", text)


def figure_gallery(figures: dict[str, Path], page: Path) -> str:
    """A folded list of the claims' figures (exotools.studies.claim_figures), linked from
    `page`."""
    if not figures:
        return ""
    lines = ["<details><summary>A figure per claim: the forward speed against time, one curve "
             "per regulator</summary>", ""]  # fmt: skip
    for text, png in figures.items():
        rel = Path("..") / png.resolve().relative_to(page.parent.parent.resolve())
        lines += [f"**{text}**", "", f"![{text}]({rel.as_posix()})", ""]
    return "\n".join([*lines, "</details>"])


def write_page(
    claims: list[Claim],
    studies: list[str],
    results_dir: Path,
    page: Path,
    criteria: Criteria | None = None,
) -> None:
    """Regenerate the page's `verdicts`, `studies` and `beside` blocks from results/."""
    page = page.resolve()
    setups_by_study = [name + suffix for name in studies for suffix, _, _ in SETUPS]
    for name in setups_by_study + [name for name, _ in BESIDE]:
        check_published(results_dir / name)
    try:
        text = read_regular(page, MAX_PAGE_BYTES, "page").decode("utf-8")
    except UnicodeDecodeError as e:
        raise ExotoolsError(f"cannot read {page}: {e}") from None
    for suffix, block, reason_field in SETUPS:
        table = verdict_table(claims, results_dir, criteria, suffix, reason_field)
        figures = write_claim_figures(claims, results_dir, suffix)
        text = replace_block(text, block, table + "\n\n" + figure_gallery(figures, page))
    # each study on every setup
    text = replace_block(
        text, "studies", studies_section(setups_by_study, results_dir.resolve(), page)
    )
    text = replace_block(text, "beside", beside_table(studies, results_dir))
    atomic_write_text(page, text)
