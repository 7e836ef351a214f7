"""The paper's claims judged on study records, the published files and the page's blocks."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from exotools.errors import ExotoolsError
from exotools.studies.criteria import paper_criteria
from exotools.studies.publishing import check_published, publish
from exotools.studies.reproduction import Claim, judge, load_claims, replace_block
from exotools.studies.study_file import load_study

ROOT = Path(__file__).resolve().parents[1]


def run(seed, final, fell=False, before=0.14, group="c", alternate=0.0):
    """A 50 s record: step velocity `before` until 20 s, then `final` (the steady state), each
    step `alternate` faster or slower than the last (a left/right alternation)."""
    t = np.arange(0.5, 50.0, 0.5)
    v = np.where(t < 20.0, before, final) + alternate * (-1.0) ** np.arange(len(t))
    return {
        "case": {"name": f"{group}, seed {seed}", "group": group, "velocity": 0.15, "seed": seed},
        "ok": True,
        "summary": {
            "fell": fell,
            "fell_at_s": 30.0 if fell else None,
            "steady_state_error": None if fell else 0.15 - final,
            "regulator_on_at_s": 20.0,
        },
        "t_step": t.tolist(),
        "v_step": v.tolist(),
    }


def claim(expect, **kw):
    baseline = ("b",) if expect in ("brings_to_target", "keeps_error", "rms_below_baseline") else ()
    return Claim(text="t", study="s", cases=("c",), expect=expect, baseline_cases=baseline, **kw)


def baselines(final, fell=False):
    return [run(s, final, fell=fell, group="b") for s in range(5)]


def test_a_claim_is_reproduced_only_when_every_seed_does_what_the_paper_says():
    slow = baselines(0.13)  # without a forward regulator: 0.02 m/s slow
    good = [run(s, 0.148) for s in range(5)]
    assert judge(claim("brings_to_target"), good + slow)[1] == "reproduced (5 of 5)"
    one_fell = [*good[:4], run(4, 0.148, fell=True)]
    figures, verdict = judge(claim("brings_to_target"), one_fell + slow)
    assert verdict == "partly (4 of 5)"
    assert "4/5 walk" in figures and "fell at 30.0" in figures and "against b: 5/5 walk" in figures
    slowed = [run(s, 0.125) for s in range(5)]
    assert judge(claim("brings_to_target"), slowed + slow)[1] == "not reproduced (0 of 5)"
    # the same runs, read against the other claims: "fails" means falls, nothing else
    assert judge(claim("misses"), slowed)[1] == "reproduced (5 of 5)"
    assert judge(claim("fails"), one_fell)[1] == "partly (1 of 5)"
    assert judge(claim("fails"), slowed)[1] == "not reproduced (0 of 5)"


def test_inside_the_band_is_not_enough_when_the_baseline_is_inside_it_too():
    """A regulator 0.002 m/s off where the run without it is 0.003 off has not brought the
    speed anywhere: the comparative claim needs half the baseline's error."""
    near = baselines(0.147)
    assert judge(claim("brings_to_target"), [run(s, 0.148) for s in range(5)] + near)[1] == (
        "not reproduced (0 of 5)"
    )
    fell = baselines(0.147, fell=True)  # against a baseline that falls, walking inside suffices
    assert judge(claim("brings_to_target"), [run(s, 0.148) for s in range(5)] + fell)[1] == (
        "reproduced (5 of 5)"
    )


def test_speeds_are_judged_on_stride_averages():
    """Steps alternating ±0.012 m/s around 0.149: every step leaves the band, every stride
    (two steps) is inside it, so the run has settled."""
    alternating = [run(s, 0.149, alternate=0.012) for s in range(5)]
    assert judge(claim("brings_to_target"), alternating + baselines(0.13))[1] == (
        "reproduced (5 of 5)"
    )


def test_converging_late_is_not_converging():
    """Inside the band at the end, but only from 45 s: 25 s after switch-on > 20 s."""
    late = run(0, 0.13)
    t = np.asarray(late["t_step"])
    late["v_step"] = np.where(t >= 45.0, 0.149, late["v_step"]).tolist()
    late["summary"]["steady_state_error"] = 0.001
    assert judge(claim("brings_to_target"), [late, *baselines(0.13)])[1].startswith("not")
    lenient = dataclasses.replace(paper_criteria(), settle_within_s=30.0)
    assert judge(claim("brings_to_target"), [late, *baselines(0.13)], lenient)[1].startswith(
        "reproduced"
    )


def test_keeping_an_error_needs_the_other_regulator_to_remove_it():
    heuristic = [run(s, 0.135) for s in range(5)]
    adaptive_fixes = [run(s, 0.149, group="b") for s in range(5)]
    assert judge(claim("keeps_error"), heuristic + adaptive_fixes)[1] == "reproduced (5 of 5)"
    adaptive_also_off = [run(s, 0.135, group="b") for s in range(5)]
    assert judge(claim("keeps_error"), heuristic + adaptive_also_off)[1].startswith("not")


def test_a_claim_on_a_missing_case_is_an_error():
    with pytest.raises(ExotoolsError, match="no runs of case"):
        judge(claim("misses"), [run(0, 0.15, group="other")])
    with pytest.raises(ExotoolsError, match="no runs of baseline case"):
        judge(claim("brings_to_target"), [run(0, 0.15)])


def test_the_committed_claims_name_real_cases_of_their_studies():
    studies, claims, _ = load_claims(ROOT / "studies" / "claims.toml")
    groups = {
        name: {
            c.get("group", c["name"]) for c in load_study(ROOT / "studies" / f"{name}.toml").cases
        }
        for name in studies
    }
    for c in claims:
        for case in (*c.cases, *c.baseline_cases):
            assert case in groups[c.study], (c.text, case)


#: a claims file's [criteria], whole
CRITERIA = "[criteria]\nband_m_s = 0.01\nsettle_within_s = 20.0\nimprovement = 0.5\n"


@pytest.mark.parametrize(
    "text, message",
    [
        (
            f'studies = ["s"]\n{CRITERIA}[[claim]]\ntext="t"\nstudy="s"\ncases=["c"]\nexpect="wins"\n',
            "expect",
        ),
        (
            f'studies = ["s"]\n{CRITERIA}[[claim]]\ntext="t"\nstudy="s"\ncases=[]\nexpect="fails"\n',
            "cases",
        ),
        (
            f'studies = ["x"]\n{CRITERIA}[[claim]]\ntext="t"\nstudy="s"\ncases=["c"]\nexpect="fails"\n',
            "not listed",
        ),
        (
            'studies = ["s"]\n[criteria]\nband_m_s = nan\nsettle_within_s = 20.0\nimprovement = 0.5\n'
            '[[claim]]\ntext="t"\nstudy="s"\ncases=["c"]\nexpect="fails"\n',
            "band_m_s",
        ),
        (
            f'studies = ["s"]\n{CRITERIA}[[claim]]\ntext="t"\nstudy="s"\ncases=["c"]\n'
            'expect="brings_to_target"\n',
            "one baseline case per case",
        ),
        ('studies = ["s"]\n[criteria]\nbandwidth = 1\n', "unknown key 'criteria.bandwidth'"),
        (f'studies = ["s"]\n{CRITERIA}[[clam]]\n', "unknown key 'clam'"),
        (
            'studies = ["s"]\n[[claim]]\ntext="t"\nstudy="s"\ncases=["c"]\nexpect="fails"\n',
            "missing key 'criteria'",
        ),
    ],
)
def test_bad_claims_files_fail_naming_the_key(tmp_path, text, message):
    path = tmp_path / "claims.toml"
    path.write_text(text)
    with pytest.raises(ExotoolsError, match=message):
        load_claims(path)


def test_publish_keeps_results_table_and_figures_without_logs_or_tracebacks(tmp_path):
    study = tmp_path / "out" / "speeds"
    (study / "case_seed_0").mkdir(parents=True)
    (study / "case_seed_0" / "log.npz").write_bytes(b"big")
    records = [run(0, 0.15), {"case": {"name": "x"}, "ok": False, "error": "E", "trace": "T"}]
    (study / "results.json").write_text(json.dumps(records))
    (study / "results.md").write_text("# t\n")
    (study / "speeds.png").write_bytes(b"png")
    results = tmp_path / "results"
    (results / "speeds").mkdir(parents=True)
    (results / "speeds" / "stale.png").write_bytes(b"old")
    target = publish(study, results)
    assert sorted(p.name for p in target.iterdir()) == [
        "manifest.json", "results.json", "results.md", "speeds.png"
    ]  # fmt: skip
    assert "trace" not in json.loads((target / "results.json").read_text())[1]
    # the table and figures are copies, byte for byte, and the manifest holds them to it
    for name in ("results.md", "speeds.png"):
        assert (target / name).read_bytes() == (study / name).read_bytes()
    manifest = json.loads((target / "manifest.json").read_text())
    assert manifest["published_from"] == str(study) and set(manifest["files"]) == {
        "results.json", "results.md", "speeds.png"
    }  # fmt: skip
    check_published(target)
    (target / "results.md").write_text("# t, re-rendered\n")
    with pytest.raises(ExotoolsError, match=r"results\.md differ from what was published"):
        check_published(target)


def test_publish_copies_no_symlink_and_keeps_the_published_folder(tmp_path):
    """`ln -s /etc/hostname leak.png` in a run folder put the host's name into results/; now
    the publish is refused, naming the file, and the published folder stays as it was."""
    study = tmp_path / "out" / "speeds"
    study.mkdir(parents=True)
    (study / "results.json").write_text(json.dumps([run(0, 0.15)]))
    (study / "results.md").write_text("# t\n")
    results = tmp_path / "results"
    before = publish(study, results)
    held = {p.name: p.read_bytes() for p in before.iterdir()}
    (study / "leak.png").symlink_to("/etc/hostname")
    with pytest.raises(ExotoolsError, match=r"leak\.png"):
        publish(study, results)
    assert {p.name: p.read_bytes() for p in before.iterdir()} == held


def test_a_published_folder_is_not_re_rendered(tmp_path):
    from exotools.studies.running import render_study

    study_file = tmp_path / "s.toml"
    study_file.write_text(
        '[study]\nlibrary = "l.json"\n[grid]\nvelocity = [0.15]\nregulator = ["none"]\n'
    )
    folder = tmp_path / "results" / "s"
    folder.mkdir(parents=True)
    (folder / "results.json").write_text("[]")
    (folder / "manifest.json").write_text("{}")
    with pytest.raises(ExotoolsError, match="is a published folder"):
        render_study(load_study(study_file), folder)


def test_publishing_into_a_checkout_refuses_absolute_paths_and_uncommitted_study_files(
    tmp_path, monkeypatch
):
    import subprocess

    checkout = tmp_path / "checkout"
    (checkout / "studies").mkdir(parents=True)
    subprocess.run(["git", "init", "-q", str(checkout)], check=True)
    (checkout / "studies" / "s.toml").write_text("# a study\n")
    subprocess.run(["git", "-C", str(checkout), "add", "studies/s.toml"], check=True)
    monkeypatch.chdir(checkout)
    study = checkout / "out" / "s"
    study.mkdir(parents=True)
    record = run(0, 0.15)
    record["case"]["library"] = "/home/someone/out/library.json"
    (study / "results.json").write_text(json.dumps([record]))
    with pytest.raises(ExotoolsError, match=r"absolute paths \('/home/someone/out/library\.json'"):
        publish(study, checkout / "results")
    record["case"]["library"] = "out/library.json"
    (study / "results.json").write_text(json.dumps([record]))
    for named in ("/tmp/s.toml", "studies/other.toml"):
        (study / "results.md").write_text(f"# s\n\nStudy file: `{named}`. More.\n")
        with pytest.raises(ExotoolsError, match="not a committed file"):
            publish(study, checkout / "results")
    (study / "results.md").write_text("# s\n\nStudy file: `studies/s.toml`. More.\n")
    assert (publish(study, checkout / "results") / "manifest.json").exists()


def test_page_blocks_are_replaced_and_a_missing_block_is_an_error():
    page = "intro\n<!-- begin verdicts -->\nold\n<!-- end verdicts -->\nprose\n"
    assert replace_block(page, "verdicts", "new") == (
        "intro\n<!-- begin verdicts -->\nnew\n<!-- end verdicts -->\nprose\n"
    )
    with pytest.raises(ExotoolsError, match="studies"):
        replace_block(page, "studies", "x")


def test_rms_below_baseline_pairs_runs_by_seed():
    regulated = [run(s, 0.149) for s in range(3)]
    baseline = [run(s, 0.14, group="b") for s in range(3)]
    figures, verdict = judge(claim("rms_below_baseline"), regulated + baseline)
    assert verdict == "reproduced (3 of 3)" and "RMS after 20 s 0.0012" in figures
    assert "RMS after 20 s 0.0100" in figures
    assert judge(claim("rms_below_baseline"), [run(0, 0.13), *baseline])[1].startswith("not")


def test_a_claim_whose_study_is_not_published_says_so(tmp_path):
    from exotools.studies.reproduction import verdict_table

    table = verdict_table([claim("misses", paper="the words")], tmp_path)
    assert "**not run yet**" in table and "results/s/" in table and "“the words”" in table
    # on the paper's ground: the same claim, its study's twin
    table = verdict_table([claim("misses")], tmp_path, suffix="_paper_ground")
    assert "results/s_paper_ground/" in table


def test_an_empty_block_is_filled():
    page = "<!-- begin studies -->\n<!-- end studies -->\n"
    assert (
        replace_block(page, "studies", "x") == "<!-- begin studies -->\nx\n<!-- end studies -->\n"
    )


def test_a_study_section_keeps_its_tables_under_the_study_heading(tmp_path):
    """A results.md's own headings after the seeds table (the estimator's) sit below the page's
    ### study heading, so they do not end the 'The studies' section."""
    from exotools.studies.reproduction import studies_section

    folder = tmp_path / "results" / "sweep"
    folder.mkdir(parents=True)
    (folder / "results.md").write_text(
        "# A sweep\n\n| run |\n\n## Over seeds\n\n| case |\n\n## Estimator\n\n| est |\n"
    )
    text = studies_section(["sweep"], tmp_path / "results", tmp_path / "docs" / "page.md")
    assert text.splitlines()[0] == "### A sweep"
    assert "#### Estimator" in text.splitlines() and "## Estimator" not in text.splitlines()
    assert "| case |" in text and "| est |" in text


def test_the_beside_table_puts_each_paper_row_next_to_the_same_row_of_the_other_setups(tmp_path):
    """A paper case that fell beside the same case on the rigid plant that walked; a study not
    published yet is a missing column, and none at all says so."""
    from exotools.provenance import strict_json
    from exotools.studies.reproduction import beside_table

    results = tmp_path / "results"
    assert "Not run yet" in beside_table(["s"], results)
    for study, records in (
        ("s", [run(k, 0.15, fell=True) for k in range(2)]),
        ("rigid_plant", [run(k, 0.148) for k in range(2)]),
    ):
        (results / study).mkdir(parents=True)
        (results / study / "results.json").write_text(strict_json(records))
    table = beside_table(["s"], results).splitlines()
    assert "rigid plant" in table[0] and "extended" not in table[0]
    assert table[2] == "| c | 0/2 walk, fell at 30.0 s | 2/2 walk, error +0.0020 ± 0.0000 |"


def test_committed_results_name_only_relative_paths_and_committed_study_files():
    import re

    from exotools.provenance import absolute_paths

    for path in sorted((ROOT / "results").rglob("results.json")):
        found = absolute_paths(json.loads(path.read_text()))
        assert not found, f"{path.relative_to(ROOT)} names {sorted(found)[0]!r}"
    for path in sorted((ROOT / "results").rglob("*.md")) + sorted(
        (ROOT / "results").rglob("*.txt")
    ):
        text = path.read_text()
        assert not re.search(r"(?<![\w.])/(work|tmp|home|root|Users)/", text), path
        for name in re.findall(r"Study file: `([^`]*)`", text):
            assert (ROOT / name).is_file(), f"{path.relative_to(ROOT)} names {name}"


def _regulated(group, regulator, final, seeds=3):
    records = [run(s, final, group=group) for s in range(seeds)]
    for r in records:
        r["case"]["regulator"] = regulator
    return records


def test_a_claim_figure_has_a_panel_per_condition_and_a_curve_per_regulator(tmp_path):
    """The paper's layout: the claim's cases and baselines share a condition when only their
    regulator differs; every regulator the study ran under that condition is drawn, the
    study's other conditions are not; the files are the same bytes when drawn again."""
    from exotools.studies.claim_figures import claim_figure, condition, write_claim_figures

    assert condition("0.15 m/s, adaptive, pelvis COM +0.1 m", "adaptive") == (
        "0.15 m/s, pelvis COM +0.1 m"
    )
    records = (
        _regulated("0.15 m/s, lateral, push A", "lateral", 0.16)
        + _regulated("0.15 m/s, foot-placement, push A", "foot-placement", 0.155)
        + _regulated("0.15 m/s, adaptive, push A", "adaptive", 0.151)
        + _regulated("0.15 m/s, lateral, push B", "lateral", 0.14)
        + _regulated("0.15 m/s, adaptive, push B", "adaptive", 0.149)
        + _regulated("0.15 m/s, adaptive, other", "adaptive", 0.15)
    )
    fig = claim_figure("t", ["0.15 m/s, adaptive, push A", "0.15 m/s, adaptive, push B"], records)
    a, b = fig.axes
    assert (a.get_title(), b.get_title()) == ("0.15 m/s, push A", "0.15 m/s, push B")
    assert [line.get_label() for line in a.get_lines() if not line.get_label().startswith("_")][
        :3
    ] == [
        "lateral only (no forward regulator) (3 seeds)",
        "heuristic (3 seeds)",
        "adaptive (3 seeds)",
    ]
    published = tmp_path / "results" / "s"
    published.mkdir(parents=True)
    (published / "results.json").write_text(json.dumps(records))
    c = Claim(text="A claim (IV-A)", study="s", cases=("0.15 m/s, adaptive, push A",),
              expect="misses")  # fmt: skip
    first = write_claim_figures([c], tmp_path / "results", "")
    svg = first[c.text].with_suffix(".svg").read_bytes()
    write_claim_figures([c], tmp_path / "results", "")
    assert first[c.text].with_suffix(".svg").read_bytes() == svg
    assert first[c.text].parent.name == "device"
