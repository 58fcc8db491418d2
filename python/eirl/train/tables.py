"""Table 1 of the README: the decoder's cross-validation accuracy across tasks, rendered from the
committed runs' ``metrics.json`` (``python -m eirl.train.tables models/*/metrics.json``), with the
paper's numbers beside ours where its text states them. ``tests/test_models.py`` checks that the
README's table is this rendering."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

#: Rates shown (of the paper's 0.1 … 0.99), besides the dense model.
RATES = ("0.1", "0.6", "0.9")
#: The paper's numbers its text states (window protocol): Sec. 5.1 for ABCD; about 99 % for A-E.
PAPER = {("ABCD", "0.1"): "70.6 %", ("ABCD", "0.6"): "67.4 %"}


def _cell(table: dict[str, Any], key: str) -> str:
    row = table.get(key)
    if row is None:
        return "—"
    return f"{100 * row['accuracy_mean']:.1f} ± {100 * row['accuracy_std']:.1f} %"


def table1(runs: list[tuple[str, dict[str, Any]]]) -> str:
    """The markdown table of the runs, each ``(folder name, metrics)``, in the order given."""
    head = ["task", "run", "domain", "split seed", "protocol", "dense", *RATES, "paper (window, 0.1 / 0.6)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, m in runs:
        for protocol in ("window", "segment"):
            if protocol not in m["cv"]:
                continue
            table = m["cv"][protocol]["table"]
            paper = " / ".join(PAPER.get((m["task"], r), "—") for r in ("0.1", "0.6")) if protocol == "window" else ""
            cells = [m["task"], f"`{name}`", m["settings"]["domain"], str(m["settings"]["seed"]), protocol]
            cells += [_cell(table, "dense"), *(_cell(table, r) for r in RATES), paper]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def load(paths: list[Path]) -> list[tuple[str, dict[str, Any]]]:
    """``(folder name, metrics)`` of each ``metrics.json``, ordered by task then folder."""
    order = ["A-E", "B-E", "C-E", "D-E", "ABCD", "ABCDE"]
    runs = [(p.parent.name, json.loads(p.read_text())) for p in paths]
    return sorted(runs, key=lambda r: (order.index(r[1]["task"]) if r[1]["task"] in order else 99, r[0]))


if __name__ == "__main__":
    print(table1(load([Path(p) for p in sys.argv[1:]])), end="")
