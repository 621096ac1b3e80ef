"""The reports of an evaluation: the paper's Table I as Markdown, and every row as CSV and JSON.

``evaluation.md`` is for people: per input configuration (3D only, 2D only, fused, ...) the counts
of classes 0/1/2 and the mean class phi beside the paper's row (5 / 32 / 63, phi 1.58), the same
split by movement, the sequences, and the failed sessions with their errors. The thresholds used
are named. ``evaluation.csv`` and ``evaluation.json`` are for programs: one row per sequence and
configuration; JSON also holds the thresholds and the tables.

Aggregates: a table counts the sequences with a class (failed ones are listed, not counted); its
MPJPE and PCK are the means of the per-sequence figures of the sequences scored against ground
truth (a class from a labels file has no such figures). A figure that was not measured is an
empty CSV cell, ``null`` in JSON, and a dash in Markdown.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from voodoo_cli.atomic import write_text_atomically
from voodoo_cli.evaluation.config import EvaluationConfig
from voodoo_cli.evaluation.scoring import SequenceScore

#: Table I of Knoop, Vacek and Dillmann (ICRA 2006): sequences of classes 0, 1, 2, and phi.
PAPER_COUNTS = (5, 32, 63)
PAPER_PHI = 1.58

#: Columns of evaluation.csv, and the keys of each row of evaluation.json's ``sequences``.
CSV_COLUMNS = (
    "sequence",
    "inputs",
    "movement",
    "subject",
    "class",
    "mpjpe_mm",
    "pck",
    "episodes",
    "longest_episode_s",
    "scored_frames",
    "source",
    "error",
)

REPORT_NAMES = {"markdown": "evaluation.md", "csv": "evaluation.csv", "json": "evaluation.json"}


@dataclass
class ClassTable:
    """One row of Table I: the sequences of one input configuration (and movement, or all)."""

    inputs: str
    movement: str  #: a movement, or "all"
    counts: tuple[int, int, int]  #: sequences of class 0, 1, 2
    failed: int  #: sessions without a class
    phi: float  #: mean class; NaN without any class
    mpjpe_mm: float  #: mean per-sequence MPJPE of the measured sequences; NaN without any
    pck: float  #: mean per-sequence PCK of the measured sequences; NaN without any
    measured: int  #: sequences scored against ground truth

    @property
    def rated(self) -> int:
        """Sequences with a class."""
        return sum(self.counts)


def class_table(scores: list[SequenceScore], inputs: str, movement: str = "all") -> ClassTable:
    """Tally ``scores`` (all of one input configuration) into one row of Table I."""
    classes = np.array([s.klass for s in scores if s.klass is not None], dtype=int)
    counts = np.bincount(classes, minlength=3)
    measured = [s for s in scores if s.klass is not None and s.scored_frames > 0]
    mpjpe = [s.mpjpe_mm for s in measured if math.isfinite(s.mpjpe_mm)]
    pck = [s.pck for s in measured if math.isfinite(s.pck)]
    return ClassTable(
        inputs=inputs,
        movement=movement,
        counts=(int(counts[0]), int(counts[1]), int(counts[2])),
        failed=sum(s.klass is None for s in scores),
        phi=float(classes.mean()) if classes.size else float("nan"),
        mpjpe_mm=float(np.mean(mpjpe)) if mpjpe else float("nan"),
        pck=float(np.mean(pck)) if pck else float("nan"),
        measured=len(measured),
    )


def class_tables(scores: list[SequenceScore]) -> dict[str, list[ClassTable]]:
    """Per input configuration (in order of first appearance): the "all" row, then one per movement."""
    tables: dict[str, list[ClassTable]] = {}
    for inputs in dict.fromkeys(s.inputs for s in scores):
        mine = [s for s in scores if s.inputs == inputs]
        movements = sorted({s.movement for s in mine})
        tables[inputs] = [class_table(mine, inputs)] + [
            class_table([s for s in mine if s.movement == m], inputs, m) for m in movements
        ]
    return tables


def _measured(score: SequenceScore, value: float | int) -> float | int | None:
    """``value`` where it was measured, else None (labels, failed sessions, NaN)."""
    if score.scored_frames == 0:
        return None
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def score_row(score: SequenceScore) -> dict[str, object]:
    """One sequence as the typed row of evaluation.json (None where not measured)."""
    return {
        "sequence": score.sequence,
        "inputs": score.inputs,
        "movement": score.movement,
        "subject": score.subject,
        "class": score.klass,
        "mpjpe_mm": _measured(score, score.mpjpe_mm),
        "pck": _measured(score, score.pck),
        "episodes": _measured(score, score.episodes),
        "longest_episode_s": _measured(score, score.longest_episode_s),
        "scored_frames": score.scored_frames,
        "source": score.source,
        "error": score.error,
    }


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _table_dict(table: ClassTable) -> dict[str, object]:
    return {
        "inputs": table.inputs,
        "movement": table.movement,
        "class_0": table.counts[0],
        "class_1": table.counts[1],
        "class_2": table.counts[2],
        "rated": table.rated,
        "failed": table.failed,
        "phi": _finite_or_none(table.phi),
        "mpjpe_mm": _finite_or_none(table.mpjpe_mm),
        "pck": _finite_or_none(table.pck),
        "measured": table.measured,
    }


def _thresholds(config: EvaluationConfig) -> dict[str, float]:
    return {
        "grace_s": config.grace_s,
        "lost_m": config.lost_m,
        "recover_s": config.recover_s,
        "pck_m": config.pck_m,
    }


def csv_text(scores: list[SequenceScore]) -> str:
    """evaluation.csv: the header :data:`CSV_COLUMNS`, one row per score; empty cell = not measured."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for score in scores:
        row = score_row(score)
        writer.writerow([_csv_cell(row[column]) for column in CSV_COLUMNS])
    return buffer.getvalue()


def _csv_cell(value: object) -> str:
    """Empty for None; floats in their shortest exact form, so they read back equal."""
    if value is None:
        return ""
    return repr(value) if isinstance(value, float) else str(value)


def json_text(scores: list[SequenceScore], config: EvaluationConfig) -> str:
    """evaluation.json: thresholds, the paper's Table I, our tables, and one row per score."""
    document = {
        "thresholds": _thresholds(config),
        "paper_table_i": {
            "class_0": PAPER_COUNTS[0],
            "class_1": PAPER_COUNTS[1],
            "class_2": PAPER_COUNTS[2],
            "phi": PAPER_PHI,
        },
        "tables": [_table_dict(t) for rows in class_tables(scores).values() for t in rows],
        "sequences": [score_row(s) for s in scores],
    }
    return json.dumps(document, indent=2, allow_nan=False) + "\n"


def _cell(value: object, digits: int | None = None) -> str:
    """A Markdown cell: a dash for None/NaN, ``digits`` decimals for floats, pipes escaped."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, float) and digits is not None:
        return f"{value:.{digits}f}"
    return " ".join(str(value).split()).replace("|", "\\|")


def _markdown_table(header: list[str], rows: list[list[str]], left: int = 1) -> list[str]:
    """A GitHub Markdown table; the first ``left`` columns left-aligned, the others right-aligned."""
    align = [":---"] * left + ["---:"] * (len(header) - left)
    return [
        "| " + " | ".join(header) + " |",
        "| " + " | ".join(align) + " |",
        *("| " + " | ".join(row) + " |" for row in rows),
    ]


def _pck_name(config: EvaluationConfig) -> str:
    return f"PCK@{100 * config.pck_m:g}cm"


def _class_row(label: str, table: ClassTable) -> list[str]:
    return [
        _cell(label),
        *(str(c) for c in table.counts),
        str(table.rated),
        _cell(table.phi, 2),
        _cell(table.mpjpe_mm, 1),
        _cell(table.pck, 3),
    ]


def markdown_text(scores: list[SequenceScore], config: EvaluationConfig) -> str:
    """evaluation.md: Table I per input configuration and movement, the sequences, the failures."""
    pck = _pck_name(config)
    class_header = ["tracking result", "0", "1", "2", "sequences", "phi", "MPJPE (mm)", pck]
    lines = [
        "# Evaluation: tracking result by class (Table I)",
        "",
        "Classes as in the paper: (0) tracking lost somewhere in the sequence, (1) acceptable "
        "deviations (lost, but recovered in time), (2) good congruence; phi is the mean class.",
        "",
        f"Thresholds used: the first {config.grace_s:g} s of a sequence are not scored "
        f"(`grace_s`); a joint further than {config.lost_m:g} m from its ground truth, or not "
        f"output, is lost (`lost_m`); an episode of loss longer than {config.recover_s:g} s, or "
        f"still running at the end, gives class 0 (`recover_s`); {pck} counts joint errors of at "
        f"most {config.pck_m:g} m (`pck_m`). MPJPE and {pck} are means over the sequences scored "
        "against ground truth; classes from a labels file have none.",
    ]
    tables = class_tables(scores)
    for inputs, rows in tables.items():
        mine = [s for s in scores if s.inputs == inputs]
        lines += ["", f"## Input configuration: {_cell(inputs)}", ""]
        paper = ["paper, Table I", *map(str, PAPER_COUNTS), str(sum(PAPER_COUNTS)),
                 f"{PAPER_PHI:.2f}", "–", "–"]
        lines += _markdown_table(class_header, [_class_row("this run", rows[0]), paper])
        if rows[0].failed:
            lines += ["", f"{rows[0].failed} failed session(s) without a class, listed at the end."]
        lines += ["", "### By movement", ""]
        movement_rows = [_class_row(t.movement, t) for t in rows[1:]]
        lines += _markdown_table(["movement", *class_header[1:]], movement_rows)
        lines += ["", "### Sequences", ""]
        lines += _markdown_table(
            ["sequence", "movement", "subject", "source", "class", "MPJPE (mm)", pck, "episodes",
             "longest episode (s)", "scored frames"],
            [
                [
                    _cell(s.sequence), _cell(s.movement), _cell(s.subject), _cell(s.source),
                    _cell(s.klass), _cell(row["mpjpe_mm"], 1), _cell(row["pck"], 3),
                    _cell(row["episodes"]), _cell(row["longest_episode_s"], 2), str(s.scored_frames),
                ]
                for s, row in ((s, score_row(s)) for s in mine)
            ],
            left=4,
        )
    failed = [s for s in scores if s.klass is None]
    lines += ["", "## Failed sessions", ""]
    if failed:
        lines += _markdown_table(
            ["sequence", "inputs", "error"],
            [[_cell(s.sequence), _cell(s.inputs), _cell(s.error)] for s in failed],
            left=3,
        )
    else:
        lines.append("None.")
    return "\n".join(lines) + "\n"


def write_reports(scores: list[SequenceScore], out_dir: Path, config: EvaluationConfig) -> dict[str, Path]:
    """Write evaluation.md, evaluation.csv and evaluation.json into ``out_dir`` (created if missing).

    Each file is written whole or not at all. Returns their paths under the keys ``markdown``,
    ``csv`` and ``json``.
    """
    texts = {
        "markdown": markdown_text(scores, config),
        "csv": csv_text(scores),
        "json": json_text(scores, config),
    }
    paths = {kind: Path(out_dir) / REPORT_NAMES[kind] for kind in texts}
    for kind, text in texts.items():
        write_text_atomically(paths[kind], text, make_folder=True)
    return paths
