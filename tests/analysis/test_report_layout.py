"""The report reads headline first: one line on what was compared, the claims table with its verdicts, the
figures the verdicts rest on, then the evidence in folds; metrics by their labels, keys only in the CSVs;
interrupted and pending jobs said as such, on a sweep that is still running."""

from __future__ import annotations

import csv
import json
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
import yaml
from planted import plant_sweep, write_job

from bayesdrive.analysis.__main__ import main
from bayesdrive.analysis.claims import PAPER_CLAIMS, Claim
from bayesdrive.analysis.compare import compare
from bayesdrive.analysis.plots import verdict_figures
from bayesdrive.analysis.report import claims_table, plain, write_report
from bayesdrive.tracking.report import markdown_tables

FAST = Claim(
    "spatial converges faster",
    "convergence/epochs_to_converge",
    "lower",
    {"dropout": "spatial"},
    {"dropout": "element"},
    short="spatial dropout converges faster",
)
ACCURATE = Claim(
    "spatial is more accurate", "test/rmse", "lower", {"dropout": "spatial"}, {"dropout": "element"}
)
FIRST_SCREEN_TEXT = 400  # characters of visible text before the claims table, at most
RESUME = "python train.py 'dropout=spatial' 'seed=3' ckpt_path=/sweep/3/checkpoints/last.ckpt"


class Outline(HTMLParser):
    """What a reader meets in report.html: the visible text before the first table, every table's header
    and whether it sits in a fold, the badges, the figures before the first fold, and the visible text."""

    def __init__(self) -> None:
        super().__init__()
        self.before, self.text, self.tables, self.badges = [], [], [], []
        self.figures_first = 0
        self.open_details = self.hidden = 0
        self.seen_details = self.in_header = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        classes = (dict(attrs).get("class") or "").split()
        if tag in ("style", "title", "pre"):
            self.hidden += 1
        elif tag == "details":
            self.open_details += 1
            self.seen_details = True
        elif tag == "table":
            self.tables.append({"header": [], "folded": self.open_details > 0})
        elif tag == "th":
            self.in_header = True
            self.tables[-1]["header"].append("")
        elif tag == "figure" and not self.seen_details:
            self.figures_first += 1
        elif tag == "span" and "badge" in classes:
            self.badges.append(classes)

    def handle_endtag(self, tag: str) -> None:
        if tag in ("style", "title", "pre"):
            self.hidden -= 1
        elif tag == "details":
            self.open_details -= 1
        elif tag == "th":
            self.in_header = False

    def handle_data(self, data: str) -> None:
        if self.hidden:
            return
        self.text.append(data)
        if not self.tables:
            self.before.append(data)
        if self.in_header:
            self.tables[-1]["header"][-1] += data


def outline(path: Path) -> Outline:
    parser = Outline()
    parser.feed(path.read_text())
    return parser


def _job(root: Path, num: int, kind: str, seed: int) -> Path:
    """A completed job with test RMSE, epochs to converge, loss curves and test predictions."""
    rng = np.random.default_rng(num)
    convergence = {
        "epochs_to_converge": float(rng.normal(5, 1)),
        "train_loss": [2.0, 1.0],
        "val_loss": [2.5, 1.5],
    }
    folder = write_job(
        root / str(num),
        [f"dropout={kind}", f"seed={seed}", "+sweep=paper"],
        seed=seed,
        test={"rmse": float(rng.normal(0.02, 0.002))},
        convergence=convergence,
    )
    target = rng.normal(0, 0.01, 40)
    (folder / "predictions").mkdir()
    np.savez(folder / "predictions" / "test.npz", target=target, mean=0.9 * target, var=np.full(40, 1e-5))
    return folder


def running_sweep(root: Path) -> Path:
    """8 planned jobs: 5 completed, 1 interrupted in fit (its record says how to resume), 1 running (a
    folder without a record, running in progress.json) and 1 not started."""
    for num, (kind, seed) in enumerate(
        [("spatial", s) for s in range(3)] + [("element", s) for s in range(3)]
    ):
        if num == 5:
            interrupted = {
                "signal": "SIGTERM",
                "phase": "fit",
                "epoch": 2,
                "step": 40,
                "checkpoint": "/sweep/3/checkpoints/last.ckpt",
                "resume": RESUME,
            }
            write_job(
                root / "5",
                ["dropout=element", "seed=2", "+sweep=paper"],
                "interrupted",
                2,
                interrupted=interrupted,
            )
        else:
            _job(root, num, kind, seed)
    running = root / "6" / ".hydra"
    running.mkdir(parents=True)
    (running / "overrides.yaml").write_text(yaml.safe_dump(["dropout=spatial", "seed=3", "+sweep=paper"]))
    (running / "config.yaml").write_text(yaml.safe_dump({"task_name": "train"}))
    (root / "multirun.yaml").write_text(
        yaml.safe_dump({"task_name": "train", "hydra": {"sweeper": {"n_trials": 8}}})
    )
    jobs = {str(n): "completed" for n in range(5)} | {"5": "interrupted", "6": "running"}
    (root / "progress.json").write_text(json.dumps({"planned": 8, "jobs": jobs, "finished": False}))
    return root


@pytest.fixture
def report(tmp_path: Path, capsys: pytest.CaptureFixture) -> tuple[Path, str]:
    sweep = running_sweep(tmp_path / "sweep")
    claims = tmp_path / "claims.yaml"
    claims.write_text(yaml.safe_dump([vars(FAST) | {"paper": "7 vs 9"}, vars(ACCURATE)]))
    assert main(["compare", str(sweep), "--claims", str(claims), "--metrics", "test/rmse"]) == 0
    return sweep / "report", capsys.readouterr().out


def test_the_html_opens_on_one_line_then_the_claims_table_then_the_verdict_figures(report) -> None:
    folder, _ = report
    page = outline(folder / "report.html")
    before = " ".join(" ".join(page.before).split())
    assert before.startswith("Comparison report Compared 7 jobs") and len(before) <= FIRST_SCREEN_TEXT
    claims, *rest = page.tables
    assert claims["header"][0] == "claim" and claims["header"][-1] == "verdict" and not claims["folded"]
    assert {"A", "B", "A - B", "p_holm", "detectable", "paper"} <= set(claims["header"])
    assert rest and all(t["folded"] for t in rest)  # every other table sits in a <details>
    assert page.figures_first == 3  # loss curves and each group's variance against the label
    assert page.badges == [["badge", "open"], ["badge", "open"]]  # not supported, coloured


def test_the_markdown_opens_the_same_way(report) -> None:
    folder, _ = report
    text = (folder / "report.md").read_text()
    head = text[: text.index("\n|")]
    assert head.startswith("# Comparison report") and len(head) <= FIRST_SCREEN_TEXT
    (header, rows), *_ = markdown_tables(text)
    assert header[0] == "claim" and header[-1] == "verdict"
    assert [r[-1] for r in rows] == ["not supported", "not supported"]  # the badge's word
    assert rows[0][0] == "spatial dropout converges faster (epochs to converge, epochs, lower is better)"
    paper = rows[0][header.index("paper")]
    assert paper.startswith("7 vs 9 (ours: ") and paper.endswith(" epochs)")  # the paper's beside ours
    assert text.index("## Jobs left out of the statistics") > text.index("| claim |")


def test_metrics_are_shown_by_label_and_kept_by_key_in_the_csvs(report) -> None:
    folder, _ = report
    visible = " ".join(outline(folder / "report.html").text)
    for key, shown in (
        ("test/rmse", "test RMSE (1/m)"),
        ("convergence/epochs_to_converge", "epochs to converge"),
    ):
        assert shown in visible and key not in visible
        assert key not in (folder / "report.md").read_text().split("```json")[0]
    with open(folder / "summary.csv") as f:
        assert {r["metric"] for r in csv.DictReader(f)} >= {"test/rmse", "convergence/epochs_to_converge"}
    with open(folder / "verdicts.csv") as f:
        assert [r["metric"] for r in csv.DictReader(f)] == ["convergence/epochs_to_converge", "test/rmse"]


def test_a_running_sweep_says_what_is_pending_and_how_to_resume_the_interrupted(report) -> None:
    folder, printed = report
    first = outline(folder / "report.html").before
    line = " ".join(" ".join(first).split())
    assert "5 completed, 1 left out (1 interrupted); 2 pending (1 running, 1 not started)" in line
    text = (folder / "report.md").read_text()
    left_out = text[text.index("## Jobs left out of the statistics") :]
    assert "interrupted by SIGTERM in fit at epoch 2, step 40" in left_out and RESUME in left_out
    assert "| running |" in left_out and "still running" in left_out
    with open(folder / "jobs.csv") as f:
        jobs = {r["job"].rsplit("/", 1)[-1]: r for r in csv.DictReader(f)}
    assert (jobs["5"]["status"], jobs["5"]["resume"]) == ("interrupted", RESUME)
    assert jobs["6"]["status"] == "running" and jobs["0"]["resume"] == ""
    assert f"resume: {RESUME}" in printed


def test_a_finished_sweep_leaves_a_job_without_a_record_missing(tmp_path: Path) -> None:
    sweep = running_sweep(tmp_path / "sweep")
    progress = json.loads((sweep / "progress.json").read_text())
    (sweep / "progress.json").write_text(json.dumps(progress | {"finished": True}))
    assert main(["compare", str(sweep), "--metrics", "test/rmse"]) == 0
    text = (sweep / "report" / "report.md").read_text()
    assert "pending" not in text.split("\n|")[0] and "2 left out (1 interrupted, 1 missing)" in text


def test_the_console_prints_in_the_report_order(report) -> None:
    _, printed = report
    lines = printed.splitlines()
    assert lines[0].startswith("Compared 7 jobs") and lines[1].startswith("Claims")
    assert lines[2].split()[:2] == ["not", "supported"] and "spatial dropout converges faster" in lines[2]
    assert "test RMSE" in lines[3] and "test/rmse" not in printed
    sweep = next(i for i, line in enumerate(lines) if line.startswith("Sweep "))
    left = lines.index("Jobs left out of the statistics:")
    assert 3 < sweep < left < len(lines) - 1 and lines[-1].startswith("report: ")


def test_the_verdict_figures_come_first_and_every_other_after() -> None:
    drawn = [
        (f"{n}.png", n)
        for n in ("loss_curves", "prediction_bands_0", "variance_0", "variance_1", "variance_2")
    ]
    drawn.append(("reliability.png", "reliability"))
    first, rest = verdict_figures(drawn)
    assert [f for f, _ in first] == ["loss_curves.png", "variance_0.png", "variance_1.png"]
    assert [f for f, _ in rest] == ["prediction_bands_0.png", "variance_2.png", "reliability.png"]


def test_badges_colour_the_verdict_and_a_claim_tested_nowhere_is_one_row(tmp_path: Path) -> None:
    """Spatial is faster (supported) and less accurate (the accuracy claim contradicted); the paper's
    held-out-condition claims have no data in either group: one "not tested" row each, not one per group."""
    rng = np.random.default_rng(0)
    fast, slow = rng.normal(5, 0.3, 6), rng.normal(9, 0.3, 6)
    plant_sweep(
        tmp_path,
        {
            "spatial": {"convergence/epochs_to_converge": fast, "test/rmse": rng.normal(0.03, 0.001, 6)},
            "element": {"convergence/epochs_to_converge": slow, "test/rmse": rng.normal(0.02, 0.001, 6)},
        },
    )
    comp = compare([tmp_path], metrics=[], claims=[FAST, ACCURATE, *PAPER_CLAIMS[-2:]])
    header, rows = claims_table(comp)
    verdicts = [plain(r[-1]) for r in rows]
    assert verdicts == ["supported", "contradicted", "not tested", "not tested"]
    write_report(comp, tmp_path / "report")
    page = outline(tmp_path / "report" / "report.html")
    assert page.badges == [["badge", "yes"], ["badge", "no"], ["badge", "none"], ["badge", "none"]]
