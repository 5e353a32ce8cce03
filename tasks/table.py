"""The evaluation table in PaLM-E's layout, built from saved `tabletalk eval --json` reports.

Reports live in one folder per row, named ``<split>-<objects>.json`` (e.g.
``docs/eval/model-state/test-3-5.json``); ``python -m tasks.table docs/eval`` prints the
markdown that docs/MODEL.md holds, so the document and the measurements cannot drift.
Missing reports show as "n/a".
"""

from __future__ import annotations

import argparse
from pathlib import Path

import msgspec

from tasks.evaluate import EvalReport
from tasks.suites import SUITES, all_tasks

ROWS = {  # folder -> row label, in PaLM-E's order
    "model-state": "model (state)",
    "model-default": "model (state), the assistant's loop (--policy default)",
    "model-noref": "model (state, w/o entity referrals)",
    "model-vit": "model (ViT + TokenLearner)",
    "oracle": "oracle",
    "random": "random",
}
COUNTS = ("3-5", "6", "8")
TAMP = ("q1", "q2", "q3", "q4", "p1", "p2")
MISSING = "n/a"


def load_reports(folder: Path) -> dict[tuple[str, str], EvalReport]:
    """(split, objects) -> report for one row's folder."""
    out = {}
    for path in sorted(folder.glob("*.json")):
        report = msgspec.json.decode(path.read_bytes(), type=EvalReport)
        out[(report.split, report.objects)] = report
    return out


def _cell(reports, split: str, objects: str, task: str) -> str:
    report = reports.get((split, objects))
    if report is None or task not in report.results:
        return MISSING
    s = report.results[task]
    return f"{s.value:.3f}" if s.metric == "f1" else f"{100 * s.value:.1f}"


def _mean_cell(reports, split: str, objects: str, tasks: tuple[str, ...]) -> str:
    """Mean success over the families; F1 families count their F1 as a rate."""
    report = reports.get((split, objects))
    if report is None or not all(t in report.results for t in tasks):
        return MISSING
    return f"{100 * sum(report.results[t].value for t in tasks) / len(tasks):.1f}"


def palm_e_table(root: Path) -> str:
    tasks = all_tasks()
    planning = tuple(t for t in SUITES["all"] if tasks[t].kind == "plan")
    header = [f"{t} {c}" for c in COUNTS for t in TAMP]
    header += ["t1", "t2", "t3", "af F1", "fd F1", "colour p1", "colour p2",
               "paraphrase (mean, 16 families)", "disturb (mean, planning)"]  # fmt: skip
    lines = ["| row | " + " | ".join(header) + " |", "|---" * (len(header) + 1) + "|"]
    for folder, label in ROWS.items():
        reports = load_reports(root / folder) if (root / folder).is_dir() else {}
        cells = [_cell(reports, "test", c, t) for c in COUNTS for t in TAMP]
        cells += [_cell(reports, "test", "3-5", t) for t in ("t1", "t2", "t3", "af", "fd")]
        cells += [_cell(reports, "color", "3-5", t) for t in ("p1", "p2")]
        cells.append(_mean_cell(reports, "paraphrase", "3-5", SUITES["all"]))
        cells.append(_mean_cell(reports, "disturb", "3-5", planning))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def family_table(root: Path, folder: str) -> str:
    """Every family at every object count and split for one row."""
    reports = load_reports(root / folder)
    columns = [("test", c) for c in COUNTS] + [("color", "3-5"), ("paraphrase", "3-5"),
                                               ("disturb", "3-5")]  # fmt: skip
    columns = [c for c in columns if c in reports]
    names = [f"{o} objects" if s == "test" else f"{s} (3-5)" for s, o in columns]
    lines = ["| task | " + " | ".join(names) + " |", "|---" * (len(names) + 1) + "|"]
    for task in SUITES["all"]:
        lines.append(f"| {task} | " + " | ".join(_cell(reports, s, o, task) for s, o in columns)
                     + " |")  # fmt: skip
    counts = ", ".join(f"{s} {o}: {reports[(s, o)].episodes} episodes/task, seed "
                       f"{reports[(s, o)].seed}" for s, o in columns)  # fmt: skip
    return "\n".join(lines) + f"\n\n{counts}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path, help="folder with one sub-folder per row")
    parser.add_argument("--families", metavar="ROW", help="the per-family table of one row")
    args = parser.parse_args(argv)
    print(family_table(args.root, args.families) if args.families else palm_e_table(args.root))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
