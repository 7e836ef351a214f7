"""`exotools study ...`: the paper's experiments from one command each, and their results."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from exotools.cli.common import add_executor_options, executor_choice_from
from exotools.errors import ExotoolsError


def register(subparsers) -> None:
    """Add the `study` command."""
    study = subparsers.add_parser("study", help="run studies (TOML files of simulation cases)")
    sub = study.add_subparsers(dest="study_command", required=True)
    run = sub.add_parser("run", help="run every case of a study, then write figures and results.md")
    run.add_argument("study", metavar="STUDY.toml")
    add_executor_options(run, "cases in parallel")
    run.add_argument("--library", metavar="LIBRARY.json", help="run every case on this library")
    run.add_argument(
        "--robot",
        metavar="TOML",
        help="the robot description the cases' library was built from (any biped)",
    )
    run.add_argument(
        "--plant",
        metavar="PLANT",
        help="run every case on this plant (\"paper-ground\": the paper's simulator's ground), "
        "with the regulators' signs measured there (controllers/signs.toml); the study's name "
        "gains its suffix (speeds_paper_ground)",
    )
    run.add_argument(
        "--switching",
        choices=["clock"],
        help="run every case under this switching rule (clock: each single support ends at "
        "tau = 1, whatever the contact), with --plant paper-ground, where its signs were "
        "measured; the study's name gains its suffix (speeds_paper_ground_clock)",
    )
    run.add_argument(
        "--gaits",
        choices=["robust"],
        help="run every case on these gaits (robust: results/library_robust.json, the gaits "
        "that carry the paper's model variants) with the paper's controller, its regulators' "
        "signs as measured on them (controllers/signs.toml); the study's name gains its suffix "
        "(speeds_robust)",
    )
    run.add_argument("--out", required=True, metavar="DIR")
    run.set_defaults(run=run_study_cmd)
    compare = sub.add_parser(
        "compare", help="check that two runs of a study agree case by case (timing aside)"
    )
    compare.add_argument("folders", nargs=2, metavar="DIR")
    compare.add_argument(
        "--common",
        action="store_true",
        help="compare only the cases both folders hold (a partial rerun against a full run)",
    )
    compare.add_argument(
        "--library",
        metavar="LIBRARY.json",
        help="first check that both folders' runs ran on this library (its content hash)",
    )
    compare.set_defaults(run=run_compare)
    publish = sub.add_parser(
        "publish", help="copy study folders' results, tables and figures (no logs) into results/"
    )
    publish.add_argument("folders", nargs="+", metavar="DIR")
    publish.add_argument("--results", default="results", metavar="DIR")
    publish.set_defaults(run=run_publish)
    page = sub.add_parser(
        "page", help="rewrite a page's verdict table and study sections from results/"
    )
    page.add_argument("claims", metavar="CLAIMS.toml")
    page.add_argument("--results", default="results", metavar="DIR")
    page.add_argument("--page", default="docs/reproduction.md", metavar="PAGE.md")
    page.set_defaults(run=run_page)
    render = sub.add_parser(
        "render", help="redraw a finished study's figures and results.md from its results.json"
    )
    render.add_argument("study", metavar="STUDY.toml")
    render.add_argument("--out", required=True, metavar="DIR", help="the study's folder")
    render.set_defaults(run=run_render)
    report = sub.add_parser("report", help="gather study folders into one self-contained HTML")
    report.add_argument("folders", nargs="+", metavar="DIR")
    report.add_argument("-o", "--output", required=True, metavar="REPORT.html")
    report.set_defaults(run=run_report)


def run_study_cmd(args: argparse.Namespace) -> int:
    """Run a study with a progress bar and a line per finished case."""
    from tqdm import tqdm

    from exotools.atomic import check_own_folder, check_writable_folder
    from exotools.provenance import relative_path
    from exotools.simulation.scenario import resolve
    from exotools.studies.running import owned_by_study, run_study
    from exotools.studies.study_file import (
        case_scenario,
        load_study,
        on_gaits,
        on_plant,
        on_switching,
        setup_of,
        with_setup_signs,
    )

    if args.gaits and args.library:
        raise ExotoolsError("give --library or --gaits, not both: each names the library")
    choice = executor_choice_from(args)
    study = load_study(args.study)
    setup = setup_of(args.plant, args.switching, args.gaits)
    if args.plant:
        study = on_plant(study, args.plant)
    if args.switching:
        study = on_switching(study, args.switching)
    if setup is not None:  # the regulators' signs as measured on that setup
        study = with_setup_signs(study, setup)
    if args.gaits:
        study = on_gaits(study, args.gaits)
    check_writable_folder(args.out)
    check_own_folder(args.out, lambda entry: owned_by_study(study, entry))
    # recorded relative to the working directory when inside it, so results name no machine
    overrides = {
        k: relative_path(getattr(args, k)) for k in ("library", "robot") if getattr(args, k)
    }
    if overrides:
        study = dataclasses.replace(study, cases=tuple({**c, **overrides} for c in study.cases))
    checked = set()
    for case in study.cases:
        pair = (case["library"], case.get("robot"))
        if pair not in checked:  # a missing library or a wrong robot is one error, not one per case
            try:
                resolve(case_scenario(case))
            except ExotoolsError as e:
                raise ExotoolsError(f"case {case['name']!r}: {e}") from None
            checked.add(pair)
    bar = tqdm(total=len(study.cases), unit="case", file=sys.stderr, dynamic_ncols=True)

    def report(r: dict) -> None:
        if r.get("resumed"):
            bar.write(f"{r['case']['name']}: already done (resumed)")
        elif r["ok"]:
            s = r["summary"]
            fell = f"fell at {s['fell_at_s']:.1f} s" if s["fell"] else "walked"
            error = s["steady_state_error"]
            error = "no complete step" if error is None or error != error else f"{error:+.4f} m/s"
            bar.write(f"{r['case']['name']}: {fell}, steady-state error {error}")
        else:
            bar.write(f"{r['case']['name']}: FAILED {r['error']}")
        bar.update(1)

    try:
        results = run_study(study, Path(args.out), args.jobs, report, choice)
    finally:
        bar.close()
    failed = sum(not r["ok"] for r in results)
    resumed = sum(bool(r.get("resumed")) for r in results)
    ran = len(results) - failed - resumed
    print(
        f"{args.out}: {ran} cases ran, {resumed} were already done, {failed} failed; "
        "figures (PNG, SVG) and results.md written"
    )
    return 1 if failed else 0


def run_report(args: argparse.Namespace) -> int:
    """One self-contained HTML page gathering study folders."""
    from exotools.studies.report import write_report

    count = write_report([Path(f) for f in args.folders], Path(args.output))
    print(f"wrote {args.output} ({count} studies)")
    return 0


def run_compare(args: argparse.Namespace) -> int:
    """Exit 0 when both folders hold the same cases with identical results and logs. Before
    the differences, one line names their cause (library, code, versions or scenario); with
    --library, a folder that ran on another library says so first."""
    from exotools.studies.compare import compare_sweeps, difference_cause, library_mismatch

    mismatches = [library_mismatch(f, args.library) for f in args.folders] if args.library else []
    for line in filter(None, mismatches):
        print(line)
    count, differences, logs = compare_sweeps(*args.folders, common_only=args.common)
    if count == 0:
        from exotools.studies.running import load_results

        a, b = ([r["case"]["name"] for r in load_results(f)] for f in args.folders)
        print(
            f"no case is in both folders: nothing to compare ({args.folders[0]} holds "
            f"{len(a)} cases, e.g. {a[0]!r}; {args.folders[1]} holds {len(b)}, e.g. {b[0]!r}: "
            "runs of two different studies?)"
            if a and b
            else "no case is in both folders: nothing to compare (one of them holds no case)"
        )
        return 1
    if differences:
        print(difference_cause(*args.folders))
    for line in differences:
        print(line)
    if differences:
        print(f"{len(differences)} differences over {count} common cases")
        return 1
    if any(mismatches):
        return 1
    if logs == count:
        print(f"{count} cases: identical results and logs (wall-clock timing aside)")
    else:
        print(
            f"{count} cases: identical results (wall-clock timing aside); logs compared for "
            f"{logs} of them, the others have no log.npz in both folders"
        )
    return 0


def run_render(args: argparse.Namespace) -> int:
    """Redraw a study folder's figures and table with the current code, from its results."""
    from exotools.studies.running import render_study
    from exotools.studies.study_file import load_study

    results = render_study(load_study(args.study), Path(args.out))
    print(f"{args.out}: figures and results.md redrawn from {len(results)} runs")
    return 0


def run_publish(args: argparse.Namespace) -> int:
    """Copy each study folder's small files into the results folder."""
    from exotools.studies.publishing import publish

    for folder in map(Path, args.folders):
        print(f"{folder} -> {publish(folder, Path(args.results))}")
    return 0


def run_page(args: argparse.Namespace) -> int:
    """Judge every claim on the committed results and rewrite the page's generated blocks."""
    from exotools.studies.reproduction import load_claims, write_page

    studies, claims, criteria = load_claims(args.claims)
    write_page(claims, studies, Path(args.results), Path(args.page), criteria)
    print(f"wrote {args.page}: {len(claims)} claims over {len(studies)} studies")
    return 0
