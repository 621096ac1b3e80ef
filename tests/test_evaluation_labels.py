"""Labels files (``sequence,class`` rated by a person) and the scores they give."""

from __future__ import annotations

import math

import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.labels import read_labels, scores_from_labels, write_labels
from voodoo_cli.evaluation.scoring import SOURCE_LABELS


def test_round_trip(tmp_path):
    labels = {"wave_01": 2, "bow, slow": 1, 'say "hi"': 0, "walk_03": 2}
    path = tmp_path / "labels.csv"
    write_labels(labels, path)
    assert read_labels(path) == labels
    assert list(read_labels(path)) == list(labels)  # file order kept
    assert path.read_text().splitlines()[0] == "sequence,class"
    assert [p.name for p in tmp_path.iterdir()] == ["labels.csv"]


def test_header_is_optional_and_blank_rows_and_spaces_are_tolerated(tmp_path):
    path = tmp_path / "l.csv"
    path.write_text("wave_01, 2\n\n bow_02 ,0\r\nclap_01,1\n")
    assert read_labels(path) == {"wave_01": 2, "bow_02": 0, "clap_01": 1}
    path.write_text("\ufeffSequence,Class\nwave_01,1\n")  # header in any case, after a BOM
    assert read_labels(path) == {"wave_01": 1}


@pytest.mark.parametrize(
    "text, message",
    [
        ("sequence,class\nwave_01,3\n", "line 2: class must be 0, 1 or 2, not '3'"),
        ("wave_01,good\n", "line 1: class must be 0, 1 or 2, not 'good'"),
        ("wave_01,1.0\n", "line 1: class must be"),
        ("wave_01,\n", "line 1: class must be"),
        ("wave_01,2\n,1\n", "line 2: the sequence name is empty"),
        ("wave_01,2,extra\n", "line 1: expected 2 cells"),
        ("wave_01\n", "line 1: expected 2 cells"),
        ("a,1\nb,2\n\na,0\n", "line 4: sequence 'a' is rated twice \\(first on line 1\\)"),
        ("sequence,class\n\n", "rates no sequence"),
        ("", "rates no sequence"),
        ("a,1\nsequence,class\n", "line 2: class must be"),  # a header only as the first row
    ],
)
def test_bad_labels_files_are_one_line_errors_naming_the_line(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(VoodooError, match=message) as error:
        read_labels(path)
    assert "\n" not in str(error.value)


def test_missing_or_binary_labels_file(tmp_path):
    with pytest.raises(VoodooError, match="not found"):
        read_labels(tmp_path / "absent.csv")
    binary = tmp_path / "b.csv"
    binary.write_bytes(b"\xff\xfe\x00a,\x001")
    with pytest.raises(VoodooError, match="UTF-8"):
        read_labels(binary)


def test_write_refuses_a_class_outside_0_1_2(tmp_path):
    with pytest.raises(VoodooError, match="class must be 0, 1 or 2"):
        write_labels({"a": 3}, tmp_path / "l.csv")
    assert not any(tmp_path.iterdir())


def test_scores_from_labels():
    labels = {"bow_01": 1, "wave_01": 2, "typo_99": 0}
    sequences = {
        "wave_01": {"movement": "wave", "subject": "anna"},
        "bow_01": {"movement": "bow"},
        "clap_01": {"movement": "clap", "subject": "ben"},
    }
    scores = scores_from_labels(labels, sequences, "fused")
    assert [(s.sequence, s.movement, s.subject, s.klass) for s in scores] == [
        ("wave_01", "wave", "anna", 2),
        ("bow_01", "bow", "", 1),
        ("clap_01", "clap", "ben", None),
        ("typo_99", "unknown", "", 0),
    ]
    assert all(s.inputs == "fused" and s.source == SOURCE_LABELS for s in scores)
    assert scores[2].error == "not rated in the labels file"
    assert all(math.isnan(s.mpjpe_mm) and math.isnan(s.pck) and s.scored_frames == 0 for s in scores)
