"""`python -m bayesdrive.analysis compare SWEEP_DIR [SWEEP_DIR ...]`: statistics, verdicts and figures;
`python -m bayesdrive.analysis ensemble SWEEP_DIR [--by KEY,...]`: a sweep's seeds as ensembles."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from bayesdrive.analysis.claims import PAPER_CLAIMS, load_claims
from bayesdrive.analysis.compare import compare
from bayesdrive.analysis.ensemble import ensembles
from bayesdrive.analysis.report import console_summary, write_report
from bayesdrive.errors import InputError
from bayesdrive.metrics.registry import COMPARE


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m bayesdrive.analysis")
    sub = p.add_subparsers(dest="command", required=True)
    c = sub.add_parser("compare", help="compare the groups of one or more sweep folders")
    c.add_argument("dirs", nargs="+", type=Path, help="sweep folders (and evaluation folders) to read")
    c.add_argument("--out", type=Path, help="report folder (default: <first dir>/report)")
    c.add_argument("--claims", type=Path, help="YAML list of claims (default: the paper's)")
    c.add_argument("--metrics", help="comma-separated metrics, e.g. test/rmse,convergence/epochs_to_converge")
    c.add_argument("--seed", type=int, default=0, help="seed of the bootstrap resampling")
    c.add_argument("--wandb", action="store_true", help="log the report as a W&B analysis run of the sweep")
    c.add_argument("--wandb-project", default="bayesdrive", help="W&B project of the analysis run")
    e = sub.add_parser(
        "ensemble", help="assemble each group's seeds into an ensemble, written as its own group"
    )
    e.add_argument("dirs", nargs="+", type=Path, help="sweep folders whose jobs saved their predictions")
    e.add_argument(
        "--by", help="comma-separated override keys, one ensemble per value (default: swept factors)"
    )
    e.add_argument("--out", type=Path, help="folder of the ensembles (default: <first dir>/ensembles)")
    return p


def _keys(text: str | None) -> list[str] | None:
    return [k.strip() for k in text.split(",") if k.strip()] if text else None


def ensemble_main(args: argparse.Namespace) -> int:
    try:
        written = ensembles(args.dirs, _keys(args.by), args.out or args.dirs[0] / "ensembles")
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    for label, folder in written.items():
        print(f"{label}: {folder}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if args.command == "ensemble":
        return ensemble_main(args)
    try:
        claims = load_claims(args.claims) if args.claims else PAPER_CLAIMS
        metrics = [m.strip() for m in args.metrics.split(",") if m.strip()] if args.metrics else COMPARE
        comparison = compare(
            args.dirs, metrics=metrics, claims=claims, seed=args.seed, strict_claims=args.claims is not None
        )
    except InputError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    report = write_report(comparison, args.out or args.dirs[0] / "report")
    print(console_summary(comparison))
    print(f"report: {report} and {report.with_suffix('.html')}")
    if args.wandb:
        from bayesdrive.tracking import log_report, sweep_group

        print(f"W&B run: {log_report(report.parent, sweep_group(args.dirs[0]), project=args.wandb_project)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
