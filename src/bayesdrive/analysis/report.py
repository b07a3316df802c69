"""The report folder of a comparison: report.md, a self-contained report.html, CSV tables, figures, stamp.

Both documents are rendered from one list of blocks, so they always say the same thing.
"""

from __future__ import annotations

import base64
import html
import json
import math
import statistics
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.analysis.compare import Comparison
from bayesdrive.analysis.plots import draw_all
from bayesdrive.analysis.stamp import stamp
from bayesdrive.records import atomic_write_json, write_csv

WIDE_MAX_GROUPS = 6  # more groups: one row per (group, metric) instead of one column per group
MD_MAX_TESTS = 60  # more pairwise tests: the Markdown keeps the significant ones, the CSV has all

Block = tuple[str, Any]


def fmt(x: Any, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def cell(s: dict[str, Any]) -> str:
    return f"{fmt(s['mean'])} +- {fmt(s['std'], 2)} [{fmt(s['ci_lo'])}, {fmt(s['ci_hi'])}] n={s['n']}"


# ---- content ------------------------------------------------------------------------------------
def summary_paragraph(comp: Comparison) -> str:
    statuses = Counter(j.status for j in comp.excluded)
    factors = sorted(set().union(*comp.factors.values())) if comp.factors else []
    counts = Counter(v["verdict"] for v in comp.verdicts)
    claims = "; ".join(_short_verdict(v) for v in comp.verdicts)
    excluded = ", ".join(f"{n} {s}" for s, n in statuses.items()) or "none"
    sweeps = "".join(f" {sweep_sentence(s)}" for s in comp.sweeps)
    return (
        f"Compared {len(comp.jobs)} jobs from {', '.join(str(d) for d in comp.dirs)} in {len(comp.groups)} "
        f"group(s) over {', '.join(factors) or 'no swept factor'} (seeds pooled); "
        f"{len(comp.jobs) - len(comp.excluded)} completed, excluded from the statistics: {excluded}.{sweeps} "
        f"Verdicts: {', '.join(f'{n} {k}' for k, n in counts.items()) or 'no claims'}. {claims}."
    )


def sweep_sentence(sweep: dict[str, Any]) -> str:
    """How far one sweep folder got: finished of planned, and what the missing jobs are."""
    if sweep["planned"] is None:
        return f"Sweep {sweep['dir']}: {sweep['finished']} jobs finished (how many were planned is unknown)."
    text = f"Sweep {sweep['dir']}: {sweep['finished']} of {sweep['planned']} planned jobs finished"
    if sweep["missing"]:
        text += (
            f", {sweep['missing']} missing ({sweep['without_record']} started without a record, "
            f"{sweep['not_started']} not started)"
        )
    if sweep["ended"] is False:
        text += "; the sweep is still running (or was killed): this report covers the finished jobs only"
    return text + "."


def _short_verdict(v: dict[str, Any]) -> str:
    stratum = f" [{v['stratum']}]" if v.get("stratum") else ""
    p = v.get("p_holm", math.nan)
    return f"{v['claim']}{stratum}: {v['verdict']}" + (f" (p_holm = {fmt(p, 2)})" if math.isfinite(p) else "")


def summary_table(comp: Comparison) -> tuple[list[str], list[list[str]]]:
    """Metrics no completed job records (e.g. ood/* without a holdout) are left out."""
    groups = list(comp.groups)
    metrics = [m for m in comp.metrics if any(comp.summary[(g, m)]["n"] for g in groups)]
    if len(groups) <= WIDE_MAX_GROUPS:
        return ["metric", *groups], [[m, *(cell(comp.summary[(g, m)]) for g in groups)] for m in metrics]
    return ["group", "metric", "mean +- std [95% CI] n"], [
        [g, m, cell(comp.summary[(g, m)])] for g in groups for m in metrics
    ]


TEST_COLUMNS = (
    "metric",
    "group_a",
    "group_b",
    "n_a",
    "n_b",
    "welch_t",
    "welch_p",
    "welch_p_holm",
    "mwu_u",
    "mwu_p",
    "mwu_p_holm",
    "p_a_less_b",
    "n_pairs",
    "mean_diff",
    "diff_ci_lo",
    "diff_ci_hi",
    "paired_t",
    "paired_t_p",
    "paired_t_p_holm",
    "wilcoxon_w",
    "wilcoxon_p",
    "wilcoxon_p_holm",
)
MD_TEST_COLUMNS = (  # the Markdown table's; tests.csv has every column
    "metric",
    "group_a",
    "group_b",
    "n_a",
    "n_b",
    "n_pairs",
    "welch_p",
    "welch_p_holm",
    "mwu_p_holm",
    "p_a_less_b",
    "mean_diff",
    "paired_t_p",
    "paired_t_p_holm",
    "wilcoxon_p_holm",
)
P_HOLM = ("welch_p_holm", "mwu_p_holm", "paired_t_p_holm", "wilcoxon_p_holm")
VERDICT_COLUMNS = (
    "claim",
    "metric",
    "group_a",
    "group_b",
    "stratum",
    "n_a",
    "n_b",
    "n_pairs",
    "mean_diff",
    "diff_ci_lo",
    "diff_ci_hi",
    "paired_t_p_holm",
    "wilcoxon_p_holm",
    "welch_p_holm",
    "mwu_p_holm",
    "p_a_less_b",
    "p_holm",
    "test",
    "mde",
    "mde_family",
    "family_size",
    "verdict",
    "text",
)


def test_table(comp: Comparison) -> tuple[list[str], list[list[str]], str]:
    rows = [t for t in comp.tests if any(math.isfinite(t[k]) for k in P_HOLM)]
    note = ""
    if len(rows) > MD_MAX_TESTS:
        rows = [t for t in rows if any(t[k] < 0.05 for k in P_HOLM)]  # NaN compares False
        note = (
            f"Only the {len(rows)} tests with p_holm < 0.05 are shown; tests.csv has all {len(comp.tests)}."
        )
    return list(MD_TEST_COLUMNS), [[fmt(t[c]) for c in MD_TEST_COLUMNS] for t in rows], note


def job_rows(comp: Comparison) -> list[list[str]]:
    return [
        [
            str(j.path),
            j.status,
            fmt(j.record.get("seed")),
            " ".join(f"{k}={v}" for k, v in j.overrides.items()),
            str(j.record.get("error") or ""),
        ]
        for j in comp.jobs
    ]


def verdict_table(comp: Comparison) -> tuple[list[str], list[list[str]]]:
    header = [
        "metric",
        "a",
        "b",
        "stratum",
        "n pairs",
        "difference a - b [95% CI]",
        "paired t",
        "Wilcoxon",
        "Welch",
        "Mann-Whitney",
        "decided by",
        "detectable (alpha 0.05 / family)",
        "verdict",
    ]
    rows = [
        [
            v["metric"],
            v["group_a"],
            v["group_b"],
            v["stratum"],
            fmt(v["n_pairs"]),
            f"{fmt(v['mean_diff'], 3)} [{fmt(v['diff_ci_lo'], 3)}, {fmt(v['diff_ci_hi'], 3)}]",
            *(fmt(v[k], 3) for k in ("paired_t_p_holm", "wilcoxon_p_holm", "welch_p_holm", "mwu_p_holm")),
            v["test"],
            f"{fmt(v['mde'], 3)} / {fmt(v['mde_family'], 3)}",
            v["verdict"],
        ]
        for v in comp.verdicts
        if "group_a" in v
    ]
    return header, rows


VERDICT_NOTE = (
    "p-values are p_holm, Holm-corrected over every test of that kind in this report. The verdict rests "
    "on the paired t test of the per-seed differences where the two arms share 2 or more seeds (seed s of "
    "both arms has the same initial weights, data order and augmentation draws), Wilcoxon where t is "
    "undefined, else on Welch (Mann-Whitney where Welch is undefined); claims against a reference value "
    "use the one-sample t and Wilcoxon tests of the group. Detectable: the true difference the deciding "
    "design finds with 80% power given the observed spread, at alpha 0.05 and at the family's alpha / m. "
    "Mean uncertainty error: the verdict uses its robust form test/mue_median (median over frames); the "
    "paper's definition test/mue (mean over frames) is reported beside it."
)


SHARE = 0.25  # the human share at which the methods' blends are compared
KAPPA_HEADER = [
    "group", "checkpoints", "best kappa", "blended RMSE", "human share", f"RMSE at share {SHARE}",
    "network RMSE", "human",
]  # fmt: skip


def kappa_table(comp: Comparison) -> list[list[str]]:
    """Per group, from evaluate.py's kappa curves: the kappa whose blended RMSE is lowest on average over
    the group's checkpoints, that RMSE (mean +- std) and mean human share; the blended RMSE where the
    human steers a fixed share (interpolated along each curve: who spends the same human effort best);
    the network and the human alone."""
    curves: dict[str, list[dict[str, Any]]] = {}
    for ev in comp.evaluations:
        group = comp.group_of(ev.get("job_dir"))
        if group is not None:
            curves.setdefault(group, []).append(ev["kappa"])
    rows = []
    for group in comp.groups:
        kappas = [c for c in curves.get(group, []) if c["kappa"] == curves[group][0]["kappa"]]
        if not kappas:
            continue
        rmse = [c["rmse"] for c in kappas]
        best = min(range(len(rmse[0])), key=lambda i: sum(r[i] for r in rmse))
        at_best = [r[best] for r in rmse]
        share = [c["human_share"][best] for c in kappas]
        rows.append(
            [
                group,
                str(len(kappas)),
                fmt(kappas[0]["kappa"][best]),
                _spread(at_best),
                fmt(statistics.mean(share), 3),
                _spread([float(np.interp(SHARE, c["human_share"], c["rmse"])) for c in kappas]),
                fmt(statistics.mean(c["rmse_network"] for c in kappas)),
                fmt(statistics.mean(c["rmse_human"] for c in kappas)),
            ]
        )
    return rows


def _spread(values: list[float]) -> str:
    return f"{fmt(statistics.mean(values))} +- {fmt(statistics.stdev(values) if len(values) > 1 else 0.0, 2)}"


def blocks(comp: Comparison, figures: list[tuple[str, str]], stamp_: dict[str, Any]) -> list[Block]:
    out: list[Block] = [("h1", "Comparison report"), ("p", summary_paragraph(comp)), ("h2", "Verdicts")]
    out.append(("list", [v["text"] for v in comp.verdicts] or ["No claims apply to this sweep."]))
    header, rows = verdict_table(comp)
    if rows:
        out += [("p", VERDICT_NOTE), ("table", (header, rows))]
    out += [
        ("h2", "Summary per group"),
        ("p", "Mean +- standard deviation over seeds, [95% bootstrap CI of the mean], n completed seeds."),
        ("table", summary_table(comp)),
    ]
    header, rows, note = test_table(comp)
    out += [
        ("h2", "Pairwise tests"),
        (
            "p",
            "Welch t and Mann-Whitney U (two-sided), and paired by seed: paired t and Wilcoxon signed-rank "
            "on the per-seed differences a - b (mean_diff, its 95% bootstrap CI, n_pairs); rows against a "
            "reference value hold one-sample tests in the paired columns. p_holm: Holm-corrected over every "
            "test of that kind in this report; p_a_less_b = P(A < B), the Mann-Whitney effect size. " + note,
        ),
        ("table", (header, rows)),
    ]
    if kappa := kappa_table(comp):
        out += [
            ("h2", "Shared control on the recorded frames"),
            (
                "p",
                "From evaluate.py's kappa curves (u = (1 - s) u_net + s u_human, s = clip(kappa Var, 0, 1),"
                " the simulated human): per group the kappa of lowest mean blended RMSE over its checkpoints"
                " (1/m), the mean human share there, the blended RMSE where the human steers a quarter of the"
                " time (interpolated along each curve), and the network and the human alone.",
            ),
            ("table", (KAPPA_HEADER, kappa)),
        ]
    excluded = [r for r, j in zip(job_rows(comp), comp.jobs, strict=True) if not j.ok]
    out += [("h2", "Jobs left out of the statistics")]
    out.append(
        ("table", (["job", "status", "seed", "overrides", "error"], excluded))
        if excluded
        else ("p", "None: every job completed.")
    )
    out.append(("h2", "Figures"))
    out += [("img", (f"figures/{name}", caption)) for name, caption in figures]
    out += [("h2", "Reproducibility"), ("code", json.dumps(stamp_, indent=2))]
    return out


# ---- rendering ----------------------------------------------------------------------------------
def _md_table(header: list[str], rows: list[list[str]]) -> str:
    esc = [[str(c).replace("|", "\\|") for c in r] for r in [header, *rows]]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in esc[1:]])


def to_markdown(content: list[Block]) -> str:
    parts = []
    for kind, value in content:
        if kind in ("h1", "h2"):
            parts.append(("# " if kind == "h1" else "## ") + value)
        elif kind == "p":
            parts.append(value)
        elif kind == "list":
            parts.append("\n".join(f"- {item}" for item in value))
        elif kind == "table":
            parts.append(_md_table(*value))
        elif kind == "img":
            parts.append(f"![{value[1]}]({value[0]})\n\n*{value[1]}*")
        elif kind == "code":
            parts.append(f"```json\n{value}\n```")
    return "\n\n".join(parts) + "\n"


def to_html(content: list[Block], folder: Path) -> str:
    e = html.escape
    parts = []
    for kind, value in content:
        if kind in ("h1", "h2"):
            parts.append(f"<{kind}>{e(value)}</{kind}>")
        elif kind == "p":
            parts.append(f"<p>{e(value)}</p>")
        elif kind == "list":
            parts.append("<ul>" + "".join(f"<li>{e(i)}</li>" for i in value) + "</ul>")
        elif kind == "table":
            header, rows = value
            head = "".join(f"<th>{e(h)}</th>" for h in header)
            body = "".join("<tr>" + "".join(f"<td>{e(str(c))}</td>" for c in r) + "</tr>" for r in rows)
            parts.append(f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>")
        elif kind == "img":
            data = base64.b64encode((folder / value[0]).read_bytes()).decode()
            parts.append(
                f'<figure><img src="data:image/png;base64,{data}" alt="{e(value[1])}">'
                f"<figcaption>{e(value[1])}</figcaption></figure>"
            )
        elif kind == "code":
            parts.append(f"<pre>{e(value)}</pre>")
    style = (
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
        "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}"
        "img{max-width:100%}figure{margin:1em 0}pre{background:#f4f4f4;padding:1em;overflow:auto}"
    )
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Comparison report</title>"
        f"<style>{style}</style></head><body>{''.join(parts)}</body></html>\n"
    )


def write_tables(comp: Comparison, out: Path) -> None:
    names = sorted(set().union(*comp.factors.values())) if comp.factors else []
    write_csv(
        out / "summary.csv",
        ["group", *names, "metric", "n", "mean", "std", "ci_lo", "ci_hi"],
        [
            [
                g,
                *(comp.factors[g].get(k, "") for k in names),
                m,
                *(comp.summary[(g, m)][c] for c in ("n", "mean", "std", "ci_lo", "ci_hi")),
            ]
            for g in comp.groups
            for m in comp.metrics
        ],
    )
    write_csv(out / "tests.csv", list(TEST_COLUMNS), [[t[c] for c in TEST_COLUMNS] for t in comp.tests])
    write_csv(out / "jobs.csv", ["job", "status", "seed", "overrides", "error"], job_rows(comp))
    write_csv(
        out / "verdicts.csv",
        list(VERDICT_COLUMNS),
        [[v.get(k, "") for k in VERDICT_COLUMNS] for v in comp.verdicts],
    )
    header, rows = summary_table(comp)
    (out / "summary.md").write_text(_md_table(header, rows) + "\n")


def write_report(comp: Comparison, out: Path) -> Path:
    """Write the whole report folder; returns the path of report.md."""
    out.mkdir(parents=True, exist_ok=True)
    figures = draw_all(comp, out / "figures")
    hashes = {g: sorted({str(j.record.get("config_hash")) for j in jobs}) for g, jobs in comp.groups.items()}
    stamp_ = stamp(hashes)
    atomic_write_json(out / "stamp.json", stamp_)
    write_tables(comp, out)
    content = blocks(comp, figures, stamp_)
    (out / "report.md").write_text(to_markdown(content))
    (out / "report.html").write_text(to_html(content, out))
    return out / "report.md"
