"""The committed decoder runs under models/: every table is the code's rendering of its
metrics.json, and the README sentences quote those metrics."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from eirl.train.cli import _table_md

ROOT = Path(__file__).resolve().parents[1]
RUNS = sorted(p.parent for p in (ROOT / "models").glob("*/metrics.json"))


def pct(row: dict, key: str = "accuracy_mean") -> str:
    return f"{100 * row[key]:.1f}"


@pytest.mark.parametrize("run", RUNS, ids=[p.name for p in RUNS])
def test_cv_table_is_the_rendering_of_metrics(run: Path) -> None:
    metrics = json.loads((run / "metrics.json").read_text())
    # Written by the code only: exactly train-decoder's rendering of the run's own metrics.
    assert (run / "cv_table.md").read_text() == _table_md(metrics["cv"], metrics["task"])
    assert (run / "accuracy_vs_pruning.png").is_file()


def test_the_confirmation_readme_quotes_both_splits() -> None:
    fresh = json.loads((ROOT / "models" / "abcd-confirm-seed1" / "metrics.json").read_text())
    shipped = json.loads((ROOT / "models" / "abcd-p0.6" / "metrics.json").read_text())
    assert fresh["settings"] == {**shipped["settings"], "seed": 1}  # the settings frozen, a new split
    assert fresh["task"] == shipped["task"] == "ABCD"
    readme = (ROOT / "models" / "abcd-confirm-seed1" / "README.md").read_text()
    for rate in ("dense", "0.1", "0.6"):
        cells = []
        for m in (fresh, shipped):
            for protocol in ("window", "segment"):
                row = m["cv"][protocol]["table"][rate]
                cells.append(f"{pct(row)} ± {pct(row, 'accuracy_std')} %")
        assert f"| {rate} | " + " | ".join(cells) + " |" in readme, rate
    seg = fresh["cv"]["segment"]["table"]["0.6"]
    assert f"**{pct(seg)} ± {pct(seg, 'accuracy_std')} %**" in readme
    # The top-level README reports the confirmation run as the headline decoder accuracy.
    top = (ROOT / "README.md").read_text()
    assert re.search(rf"{re.escape(pct(seg))} ± {re.escape(pct(seg, 'accuracy_std'))} %", top)


def test_readme_table1_is_the_rendering_of_the_committed_runs() -> None:
    from eirl.train.tables import load, table1

    top = (ROOT / "README.md").read_text()
    match = re.search(r"<!-- table1: [^\n]*-->\n(.*?)<!-- /table1 -->", top, flags=re.S)
    assert match, "README.md has no Table 1 block"
    expected = table1(load(sorted((ROOT / "models").glob("*/metrics.json"))))
    assert match.group(1) == expected, (
        "README Table 1 is stale: paste `python -m eirl.train.tables models/*/metrics.json`"
    )
