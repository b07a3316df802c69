"""The report folder of a comparison: report.md, a self-contained report.html, CSV tables, figures, stamp.

Both documents are rendered from one list of blocks, so they always say the same thing, in the order a
reader needs it: one line on what was compared, the claims with their verdicts, the figures the verdicts
rest on; then the evidence in folds (`<details>` in HTML, headings in Markdown). Metrics are shown by
their registry labels; the CSVs keep the record keys.
"""

from __future__ import annotations

import base64
import html
import json
import math
import statistics
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bayesdrive.analysis.claims import Claim
from bayesdrive.analysis.compare import Comparison
from bayesdrive.analysis.jobs import Job
from bayesdrive.analysis.plots import draw_all, verdict_figures
from bayesdrive.analysis.stamp import stamp
from bayesdrive.metrics.registry import direction, label, unit
from bayesdrive.progress import RUNNING
from bayesdrive.records import atomic_write_json, write_csv

WIDE_MAX_GROUPS = 6  # more groups: one row per (group, metric) instead of one column per group
MD_MAX_TESTS = 60  # more pairwise tests: the Markdown keeps the significant ones, the CSV has all

# (kind, value): h1, p, table, img, figures (a row of img), code, fold (title, blocks)
Block = tuple[str, Any]


def fmt(x: Any, digits: int = 4) -> str:
    """`digits` significant digits; whole numbers below a million stay whole (180, not 1.8e+02)."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    if isinstance(x, float) and 10**digits <= abs(x) < 1e6:
        return f"{x:.0f}"
    return f"{x:.{digits}g}" if isinstance(x, float) else str(x)


def cell(s: dict[str, Any]) -> str:
    return f"{fmt(s['mean'])} +- {fmt(s['std'], 2)} [{fmt(s['ci_lo'])}, {fmt(s['ci_hi'])}] n={s['n']}"


# ---- content ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Rich:
    """A table cell with more than its text: a note (a second, smaller line in HTML, in brackets in
    Markdown and on the console) or a badge (coloured in HTML, the word elsewhere)."""

    text: str
    note: str = ""
    badge: str = ""  # the badge's CSS class

    def plain(self) -> str:
        return f"{self.text} ({self.note})" if self.note else self.text


Cell = str | Rich
BADGES = {  # verdict (verdicts.csv) -> the word of its badge and the badge's CSS class
    "supported": ("supported", "yes"),
    "contradicted": ("contradicted", "no"),
    "not supported by these data": ("not supported", "open"),
    "not testable": ("not testable", "none"),
    "not tested": ("not tested", "none"),
}


def plain(c: Cell) -> str:
    return c.plain() if isinstance(c, Rich) else str(c)


def badge(verdict: str) -> Rich:
    word, css = BADGES.get(verdict, (verdict, "none"))
    return Rich(word, badge=css)


def _count(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def headline(comp: Comparison) -> str:
    """The report's first line: what was compared, how many jobs completed, were left out, are pending."""
    factors = sorted(set().union(*comp.factors.values())) if comp.factors else []
    pending = sum(s["pending"] for s in comp.sweeps)
    running = sum(s["running"] for s in comp.sweeps if s["pending"])
    left = Counter(j.status for j in comp.excluded)
    left[RUNNING] -= running  # pending, not left out
    left = +left
    text = (
        f"Compared {_count(len(comp.jobs), 'job')} of {', '.join(str(d) for d in comp.dirs)} in "
        f"{_count(len(comp.groups), 'group')} over {', '.join(factors) or 'no swept factor'} (seeds pooled): "
        f"{len(comp.jobs) - len(comp.excluded)} completed, "
    )
    text += (
        f"{sum(left.values())} left out ({', '.join(f'{n} {s}' for s, n in left.items())})"
        if left
        else "none left out"
    )
    if pending:
        text += (
            f"; {pending} pending ({running} running, {pending - running} not started): the verdicts so far"
        )
    if stopped := [sweep["stopped"] for sweep in comp.sweeps if sweep.get("stopped")]:
        text += f"; stopped by {stopped[0].get('signal', 'a signal')} (how to resume: Jobs left out)"
    return text + "."


def sweep_sentence(sweep: dict[str, Any]) -> str:
    """How far one sweep folder got: finished of planned, and what the missing jobs are."""
    if sweep["planned"] is None:
        return f"Sweep {sweep['dir']}: {sweep['finished']} jobs finished (how many were planned is unknown)."
    text = f"Sweep {sweep['dir']}: {sweep['finished']} of {sweep['planned']} planned jobs finished"
    if sweep["missing"]:
        stopped = f"{sweep['interrupted']} interrupted, " if sweep.get("interrupted") else ""
        text += (
            f", {sweep['missing']} missing ({stopped}{sweep['without_record']} started without a record, "
            f"{sweep['not_started']} not started)"
        )
    if stopped := sweep.get("stopped"):
        signal = stopped.get("signal", "a signal")
        text += f"; the sweep was stopped by {signal}, resume it with: {stopped.get('resume')}"
    elif sweep["ended"] is False:
        text += "; the sweep is still running (or was killed): this report covers the finished jobs only"
    return text + "."


def _difference(v: dict[str, Any]) -> str:
    return f"{fmt(v['mean_diff'], 3)} [{fmt(v['diff_ci_lo'], 3)}, {fmt(v['diff_ci_hi'], 3)}]"


def _detectable(v: dict[str, Any]) -> Rich:
    family = v["mde_family"]
    return Rich(
        fmt(v["mde"], 2), f"{fmt(family, 2)} at alpha/{v['family_size']}" if math.isfinite(family) else ""
    )


def _arm(summary: dict[str, Any], group: str) -> Rich:
    return Rich(f"{fmt(summary['mean'], 3)} +- {fmt(summary['std'], 2)}", f"{group}, n={summary['n']}")


def _claim_cell(claim: Claim) -> Rich:
    """The claim in words, and under it the metric: its label, unit and which way the claim calls better.
    (The stratum is in the arms' group labels.)"""
    about = [label(claim.metric, with_unit=False), unit(claim.metric), f"{claim.better} is better"]
    return Rich(claim.short, ", ".join(a for a in about if a))


def _paper_cell(comp: Comparison, claim: Claim, v: dict[str, Any]) -> Cell:
    """The paper's numbers beside ours in the paper's definition (the claim's `beside` metric, if any)."""
    if not claim.paper:
        return ""
    ours = claim.beside or claim.metric
    a, b = comp.summary.get((v["group_a"], ours)), comp.summary.get((v["group_b"], ours))
    ours_text = f"ours: {fmt(a['mean'], 3)} vs {fmt(b['mean'], 3)} {unit(ours)}".strip() if a and b else ""
    return Rich(claim.paper, "; ".join(t for t in (claim.paper_note, ours_text) if t))


def claim_entries(comp: Comparison) -> list[dict[str, Cell]]:
    """One entry per claim and stratum, by column of the claims table; a claim not tested anywhere is one
    entry (its strata would all say the same)."""
    claims = {(c.text, c.metric): c for c in comp.claims}
    untested = {
        key
        for key in {(v["claim"], v["metric"]) for v in comp.verdicts}
        if all(v["verdict"] == "not tested" for v in comp.verdicts if (v["claim"], v["metric"]) == key)
    }
    out, shown = [], set()
    for v in comp.verdicts:
        key = (v["claim"], v["metric"])
        claim = claims[key]
        if key in untested:
            if key not in shown:
                shown.add(key)
                out.append({"claim": _claim_cell(claim), "verdict": badge("not tested")})
            continue
        if "group_a" not in v or v["verdict"] == "not tested":
            out.append(
                {
                    "claim": _claim_cell(claim),
                    "A": Rich("-", v.get("stratum", "")),
                    "verdict": badge(v["verdict"]),
                }
            )
            continue
        one_sample = claim.reference is not None
        out.append(
            {
                "claim": _claim_cell(claim),
                "A": _arm(comp.summary[(v["group_a"], v["metric"])], v["group_a"]),
                "B": Rich(v["group_b"])
                if one_sample
                else _arm(comp.summary[(v["group_b"], v["metric"])], v["group_b"]),
                "A - B": Rich(
                    fmt(v["mean_diff"], 2), f"95% CI {fmt(v['diff_ci_lo'], 2)}, {fmt(v['diff_ci_hi'], 2)}"
                ),
                "p_holm": Rich(fmt(v["p_holm"], 2), v["test"]),
                "detectable": _detectable(v),
                "paper": _paper_cell(comp, claim, v),
                "verdict": badge(v["verdict"]),
            }
        )
    return out


CLAIM_COLUMNS = ("claim", "A", "B", "A - B", "p_holm", "detectable", "paper", "verdict")
CLAIMS_NOTE = (
    "A, B: mean +- std over seeds. A - B: the mean difference (of the per-seed differences where the arms "
    "share seeds) and its 95% bootstrap CI. p_holm: the Holm-corrected p of the deciding test, named under "
    "it. Detectable: the difference the design finds with 80% power at alpha 0.05, and under it at the "
    "family's alpha / m. Below: every test, the jobs left out, every figure and the methods."
)


def claims_table(comp: Comparison) -> tuple[list[str], list[list[Cell]]]:
    """The report's first table; the paper column only where some claim gives the paper's numbers."""
    entries = claim_entries(comp)
    columns = [c for c in CLAIM_COLUMNS if c != "paper" or any(e.get("paper") for e in entries)]
    return columns, [[e.get(c, "" if c == "paper" else "-") for c in columns] for e in entries]


def left_out_lines(comp: Comparison, most: int = 10) -> list[str]:
    """The jobs left out of the statistics, one line each (why, and how to resume an interrupted one)."""
    lines = []
    for job in comp.excluded[:most]:
        why, resume = job_note(job)
        lines.append(
            f"  {job.status}: {job.path}"
            + (f": {why}" if why else "")
            + (f"; resume: {resume}" if resume else "")
        )
    if len(comp.excluded) > most:
        lines.append(f"  and {len(comp.excluded) - most} more (jobs.csv)")
    return lines


def console_summary(comp: Comparison) -> str:
    """What `compare` prints, in the report's order: the headline, one line per claim, then the sweeps'
    progress and the jobs left out."""
    lines = [headline(comp), "Claims (A vs B, A - B [95% CI], p_holm):"]
    for e in claim_entries(comp):
        numbers = "; ".join(plain(e[c]) for c in ("A", "B", "A - B", "p_holm") if c in e)
        lines.append(f"  {plain(e['verdict']):<14}{plain(e['claim'])}" + (f": {numbers}" if numbers else ""))
    lines += [sweep_sentence(s) for s in comp.sweeps]
    if comp.excluded:
        lines += ["Jobs left out of the statistics:", *left_out_lines(comp)]
    return "\n".join(lines)


def summary_table(comp: Comparison) -> tuple[list[str], list[list[str]]]:
    """Metrics no completed job records (e.g. ood/* without a holdout) are left out."""
    groups = list(comp.groups)
    metrics = [m for m in comp.metrics if any(comp.summary[(g, m)]["n"] for g in groups)]
    shown = {m: ", ".join(t for t in (label(m), direction(m)) if t) for m in metrics}
    if len(groups) <= WIDE_MAX_GROUPS:
        return ["metric", *groups], [
            [shown[m], *(cell(comp.summary[(g, m)]) for g in groups)] for m in metrics
        ]
    return ["group", "metric", "mean +- std [95% CI] n"], [
        [g, shown[m], cell(comp.summary[(g, m)])] for g in groups for m in metrics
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
    shown = [[label(t["metric"]), *(fmt(t[c]) for c in MD_TEST_COLUMNS[1:])] for t in rows]
    return list(MD_TEST_COLUMNS), shown, note


JOB_COLUMNS = ("job", "status", "seed", "overrides", "error", "resume")


def job_note(job: Job) -> tuple[str, str]:
    """Why a job has no verdict to give, and the command that resumes it (an interrupted job's)."""
    stop = job.record.get("interrupted")
    if not isinstance(stop, dict):
        return str(job.record.get("error") or ""), ""
    where = ", ".join(f"{k} {stop[k]}" for k in ("epoch", "step") if stop.get(k) is not None)
    why = f"interrupted by {stop.get('signal', 'a signal')} in {stop.get('phase', 'an unknown phase')}"
    why += (f" at {where}" if where else "") + (
        f"; checkpoint {stop['checkpoint']}" if stop.get("checkpoint") else ""
    )
    return why, str(stop.get("resume") or "")


def job_rows(comp: Comparison, jobs: list[Job] | None = None) -> list[list[str]]:
    return [
        [
            str(j.path),
            j.status,
            fmt(j.record.get("seed")),
            " ".join(f"{k}={v}" for k, v in j.overrides.items()),
            *job_note(j),
        ]
        for j in (comp.jobs if jobs is None else jobs)
    ]


def verdict_table(comp: Comparison) -> tuple[list[str], list[list[str]]]:
    """Every tested verdict with all four p_holm, the deciding test and both detectable differences."""
    header = [
        "claim",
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
    claims = {(c.text, c.metric): c.short for c in comp.claims}
    rows = [
        [
            claims.get((v["claim"], v["metric"]), v["claim"]),
            label(v["metric"]),
            v["group_a"],
            v["group_b"],
            v["stratum"],
            fmt(v["n_pairs"]),
            _difference(v),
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
    "Uncertainty error |y - E[y|x]| / Var[y|x]: the verdict uses its robust form, the median over frames; "
    "the paper's definition, the mean over frames (dominated by the frames of smallest variance), stands "
    "beside the paper's numbers in the claims table and in the summary and tests."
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


SUMMARY_NOTE = "Mean +- standard deviation over seeds, [95% bootstrap CI of the mean], n completed seeds."
TESTS_NOTE = (
    "Welch t and Mann-Whitney U (two-sided), and paired by seed: paired t and Wilcoxon signed-rank "
    "on the per-seed differences a - b (mean_diff, its 95% bootstrap CI, n_pairs); rows against a "
    "reference value hold one-sample tests in the paired columns. p_holm: Holm-corrected over every "
    "test of that kind in this report; p_a_less_b = P(A < B), the Mann-Whitney effect size. "
)
KAPPA_NOTE = (
    "From evaluate.py's kappa curves (u = (1 - s) u_net + s u_human, s = clip(kappa Var, 0, 1), the "
    "simulated human): per group the kappa of lowest mean blended RMSE over its checkpoints (1/m), the mean "
    "human share there, the blended RMSE where the human steers a quarter of the time (interpolated along "
    "each curve), and the network and the human alone."
)


def first_screen(comp: Comparison, figures: list[tuple[str, str]]) -> list[Block]:
    """What a reader sees first: the headline, the claims and the figures the verdicts rest on."""
    out: list[Block] = [("h1", "Comparison report"), ("p", headline(comp))]
    header, rows = claims_table(comp)
    out += (
        [("table", (header, rows)), ("p", CLAIMS_NOTE)] if rows else [("p", "No claims apply to this sweep.")]
    )
    return out + ([("figures", figures)] if figures else [])


def _fold(title: str, *content: Block) -> Block:
    return ("fold", (title, list(content)))


def evidence(comp: Comparison, figures: list[tuple[str, str]], stamp_: dict[str, Any]) -> list[Block]:
    """Everything under the first screen, each part a fold a reader can open or skip."""
    header, rows = verdict_table(comp)
    out = [_fold("Verdicts in full", ("table", (header, rows)) if rows else ("p", "None tested."))]
    out.append(_fold("Summary per group", ("p", SUMMARY_NOTE), ("table", summary_table(comp))))
    header, rows, note = test_table(comp)
    out.append(_fold("Pairwise tests", ("p", TESTS_NOTE + note), ("table", (header, rows))))
    if kappa := kappa_table(comp):
        out.append(
            _fold(
                "Shared control on the recorded frames", ("p", KAPPA_NOTE), ("table", (KAPPA_HEADER, kappa))
            )
        )
    left: Block = (
        ("table", (list(JOB_COLUMNS), job_rows(comp, comp.excluded)))
        if comp.excluded
        else ("p", "None: every job completed.")
    )
    out.append(
        _fold("Jobs left out of the statistics", *(("p", sweep_sentence(s)) for s in comp.sweeps), left)
    )
    if figures:
        out.append(_fold("Every other figure", *(("img", f) for f in figures)))
    out.append(_fold("Methods", ("p", VERDICT_NOTE)))
    return out + [_fold("Reproducibility", ("code", json.dumps(stamp_, indent=2)))]


def blocks(comp: Comparison, figures: list[tuple[str, str]], stamp_: dict[str, Any]) -> list[Block]:
    """The report, headline first and the evidence under it; `figures`: (file name, caption) in figures/."""
    first, rest = (
        [(f"figures/{name}", caption) for name, caption in part] for part in verdict_figures(figures)
    )
    return first_screen(comp, first) + evidence(comp, rest, stamp_)


# ---- rendering ----------------------------------------------------------------------------------
def _md_table(header: list[str], rows: list[list[Cell]]) -> str:
    esc = [[plain(c).replace("|", "\\|") for c in r] for r in [header, *rows]]
    lines = ["| " + " | ".join(esc[0]) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in esc[1:]])


def _md_block(kind: str, value: Any) -> str:
    if kind == "h1":
        return f"# {value}"
    if kind == "table":
        return _md_table(*value)
    if kind == "img":
        return f"![{value[1]}]({value[0]})\n\n*{value[1]}*"
    if kind == "figures":
        return "\n\n".join(_md_block("img", f) for f in value)
    if kind == "code":
        return f"```json\n{value}\n```"
    if kind == "fold":  # Markdown has no fold: a heading to skip to
        return "\n\n".join([f"## {value[0]}", *(_md_block(*b) for b in value[1])])
    return str(value)  # p


def to_markdown(content: list[Block]) -> str:
    return "\n\n".join(_md_block(*b) for b in content) + "\n"


def _html_cell(c: Cell, tag: str = "td") -> str:
    e = html.escape
    if not isinstance(c, Rich):
        return f"<{tag}>{e(str(c))}</{tag}>"
    text = f'<span class="badge {c.badge}">{e(c.text)}</span>' if c.badge else e(c.text)
    return f"<{tag}>{text}" + (f'<div class="note">{e(c.note)}</div>' if c.note else "") + f"</{tag}>"


def _html_figure(path: str, caption: str, folder: Path) -> str:
    data = base64.b64encode((folder / path).read_bytes()).decode()
    e = html.escape
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{e(caption)}">'
        f"<figcaption>{e(caption)}</figcaption></figure>"
    )


def _html_block(kind: str, value: Any, folder: Path) -> str:
    e = html.escape
    if kind == "h1":
        return f"<h1>{e(value)}</h1>"
    if kind == "table":
        header, rows = value
        head = "".join(_html_cell(h, "th") for h in header)
        body = "".join("<tr>" + "".join(_html_cell(c) for c in r) + "</tr>" for r in rows)
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    if kind == "img":
        return _html_figure(*value, folder)
    if kind == "figures":
        return '<div class="figures">' + "".join(_html_figure(*f, folder) for f in value) + "</div>"
    if kind == "code":
        return f"<pre>{e(value)}</pre>"
    if kind == "fold":
        inner = "".join(_html_block(*b, folder) for b in value[1])
        return f"<details><summary><h2>{e(value[0])}</h2></summary>{inner}</details>"
    return f"<p>{e(value)}</p>"


STYLE = (  # the first table (the claims) is the body's own; every other sits in a fold
    "body{font-family:system-ui,sans-serif;max-width:1250px;margin:1em auto;padding:0 12px;line-height:1.35;"
    "color:#222}h1{font-size:22px;margin:0 0 .3em}h2{font-size:17px;display:inline}p{margin:.4em 0}"
    "table{border-collapse:collapse;font-size:12px;margin:.5em 0}td,th{border:1px solid #ddd;padding:3px 6px;"
    "vertical-align:top;text-align:left}th{background:#f3f3f3}"
    "body>table{font-size:13px}body>table tr:nth-child(even){background:#fafafa}"
    "body>table td{white-space:nowrap}.note{color:#666;font-size:11px}"
    "body>table td:first-child{white-space:normal;min-width:260px}"
    "body>table td:nth-last-child(2) .note{white-space:normal;max-width:190px}"  # the paper's numbers
    "body>table+p{color:#555;font-size:12px}"
    ".badge{display:inline-block;padding:1px 9px;border-radius:10px;font-weight:600;white-space:nowrap}"
    ".yes{background:#d1f0d9;color:#11602b}.no{background:#f9d4d7;color:#8a1622}"
    ".open{background:#fdeec8;color:#7a5300}.none{background:#e8e8e8;color:#555}"
    ".figures{display:flex;gap:12px;align-items:flex-start}.figures figure{flex:1 1 0;margin:0}"
    ".figures figcaption{font-size:11px;color:#555}"
    "img{max-width:100%}figure{margin:1em 0}pre{background:#f4f4f4;padding:1em;overflow:auto}"
    "details{margin:.6em 0;border-top:1px solid #ddd;padding-top:.3em}summary{cursor:pointer}"
)


def to_html(content: list[Block], folder: Path) -> str:
    body = "".join(_html_block(*b, folder) for b in content)
    return (
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Comparison report</title>"
        f"<style>{STYLE}</style></head><body>{body}</body></html>\n"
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
    write_csv(out / "jobs.csv", list(JOB_COLUMNS), job_rows(comp))
    write_csv(
        out / "verdicts.csv",
        list(VERDICT_COLUMNS),
        [[v.get(k, "") for k in VERDICT_COLUMNS] for v in comp.verdicts],
    )
    header, rows = summary_table(comp)
    (out / "summary.md").write_text(_md_table(header, rows) + "\n")
    header, rows = claims_table(comp)
    (out / "claims.md").write_text(_md_table(header, rows) + "\n")  # the W&B report's first table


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
