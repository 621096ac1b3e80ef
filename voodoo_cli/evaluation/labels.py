"""Classes rated by a person: the labels file of the paper's manual protocol.

A labels file is CSV with two columns, ``sequence,class``, one rated sequence a row, class 0
(tracking lost), 1 (acceptable deviations) or 2 (good congruence). A first row that reads
``sequence,class`` is a header; blank rows are skipped. Cells may carry spaces around them.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from voodoo_cli.atomic import write_text_atomically
from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.scoring import SOURCE_LABELS, SequenceScore, failed_score

HEADER = ("sequence", "class")
CLASSES = (0, 1, 2)

#: Movement of a sequence whose metadata does not name one.
UNKNOWN_MOVEMENT = "unknown"


def read_labels(path: Path) -> dict[str, int]:
    """The ratings of the labels file at ``path``: sequence name -> class, in file order.

    Raises VoodooError naming the line for a missing or unreadable file, a row without exactly two
    cells, an empty sequence name, a class other than 0/1/2, a sequence rated twice, or a file
    without any rating.
    """
    path = Path(path)
    if not path.is_file():
        raise VoodooError(f"labels file not found: {path}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise VoodooError(f"labels file {path} cannot be read as UTF-8 text: {exc}") from None
    labels: dict[str, int] = {}
    first_line: dict[str, int] = {}
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as exc:
        raise VoodooError(f"labels file {path} is not valid CSV: {exc}") from None
    for line, row in enumerate(rows, start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells):
            continue
        where = f"labels file {path} line {line}"
        if len(cells) != 2:
            raise VoodooError(f"{where}: expected 2 cells 'sequence,class', found {len(cells)}")
        if not labels and tuple(cell.lower() for cell in cells) == HEADER:
            continue
        sequence, klass = cells
        if not sequence:
            raise VoodooError(f"{where}: the sequence name is empty")
        if klass not in {str(c) for c in CLASSES}:
            raise VoodooError(f"{where}: class must be 0, 1 or 2, not {klass!r}")
        if sequence in labels:
            raise VoodooError(
                f"{where}: sequence {sequence!r} is rated twice (first on line {first_line[sequence]})"
            )
        labels[sequence] = int(klass)
        first_line[sequence] = line
    if not labels:
        raise VoodooError(f"labels file {path} rates no sequence")
    return labels


def write_labels(labels: dict[str, int], path: Path) -> None:
    """Write ``labels`` (sequence -> class 0/1/2) as a labels file with its header, whole or not at all."""
    bad = {name: klass for name, klass in labels.items() if klass not in CLASSES or not name.strip()}
    if bad:
        name, klass = next(iter(bad.items()))
        raise VoodooError(f"cannot write label {klass!r} for sequence {name!r}: class must be 0, 1 or 2")
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(HEADER)
    writer.writerows((name, klass) for name, klass in labels.items())
    write_text_atomically(Path(path), buffer.getvalue(), make_folder=True)


def scores_from_labels(
    labels: dict[str, int], sequences: dict[str, dict[str, str]], inputs: str
) -> list[SequenceScore]:
    """Rows of the reports from rated classes.

    ``sequences`` maps each sequence found to its ``voodoo.sequence`` metadata (``movement``,
    ``subject``). Every sequence found gets a row, in that order; one without a rating is a
    failed row saying so. Rated sequences that were not found follow, in file order, with movement
    ``unknown``, so that no rating goes missing from the table. No figure is measured here
    (MPJPE, PCK, episode length NaN).
    """
    scores = []
    for name in [*sequences, *(name for name in labels if name not in sequences)]:
        meta = sequences.get(name, {})
        names = dict(
            sequence=name,
            movement=meta.get("movement") or UNKNOWN_MOVEMENT,
            subject=meta.get("subject", ""),
            inputs=inputs,
        )
        if name not in labels:
            scores.append(failed_score(**names, error="not rated in the labels file", source=SOURCE_LABELS))
            continue
        scores.append(
            SequenceScore(
                **names,
                klass=labels[name],
                mpjpe_mm=float("nan"),
                pck=float("nan"),
                episodes=0,
                longest_episode_s=float("nan"),
                scored_frames=0,
                source=SOURCE_LABELS,
            )
        )
    return scores
