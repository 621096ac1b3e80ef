"""The reports: Markdown Table I, CSV and JSON agree with each other and with the scores."""

from __future__ import annotations

import csv
import json
import math
import os
from collections import Counter

import numpy as np
import pytest

from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.config import EvaluationConfig
from voodoo_cli.evaluation.labels import scores_from_labels
from voodoo_cli.evaluation.report import CSV_COLUMNS, write_reports
from voodoo_cli.evaluation.scoring import GroundTruth, SequenceScore, Track, failed_score, score_sequence

CONFIG = EvaluationConfig(grace_s=0.4, lost_m=0.25, recover_s=1.5, pck_m=0.05)


def measured(sequence, movement, inputs, klass, mpjpe, pck, episodes=0, longest=0.0, subject="anna"):
    return SequenceScore(sequence, movement, subject, inputs, klass, mpjpe, pck, episodes, longest, 100)


def mixed_scores() -> list[SequenceScore]:
    """Two input configurations, three movements, a failure, and one labelled configuration."""
    scores = [
        measured("wave_01", "wave", "3d", 0, 210.5, 0.31, 2, 2.5),
        measured("wave_02", "wave", "3d", 1, 80.25, 0.62, 1, 0.9),
        measured("bow_01", "bow", "3d", 2, 40.0, 0.875),
        measured("wave_01", "wave", "fused", 2, 30.125, 0.9),
        measured("wave_02", "wave", "fused", 1, 55.0, 0.7, 3, 1.2),
        measured("bow_01", "bow", "fused", 2, 35.5, 0.85),
        failed_score(sequence="clap|01", movement="clap", subject="", inputs="fused",
                     error="no camera data: the file has neither /tof/depth nor /stereo"),
    ]
    scores += scores_from_labels({"wave_01": 1, "bow_01": 2}, {"wave_01": {"movement": "wave"},
                                                              "bow_01": {"movement": "bow"}}, "manual")
    return scores


@pytest.fixture
def reports(tmp_path):
    scores = mixed_scores()
    paths = write_reports(scores, tmp_path / "out", CONFIG)
    return scores, paths


def test_writes_the_three_files_and_nothing_else(reports, tmp_path):
    _, paths = reports
    assert {k: p.name for k, p in paths.items()} == {
        "markdown": "evaluation.md", "csv": "evaluation.csv", "json": "evaluation.json"}
    assert sorted(os.listdir(tmp_path / "out")) == ["evaluation.csv", "evaluation.json", "evaluation.md"]


def _number(text):
    return None if text == "" else float(text)


def test_csv_and_json_rows_are_the_scores(reports):
    scores, paths = reports
    with paths["csv"].open(newline="") as file:
        rows = list(csv.DictReader(file))
    document = json.loads(paths["json"].read_text())
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == len(document["sequences"]) == len(scores)
    for score, row, item in zip(scores, rows, document["sequences"]):
        assert row["sequence"] == item["sequence"] == score.sequence
        assert row["inputs"] == item["inputs"] == score.inputs
        assert row["movement"] == item["movement"] == score.movement
        assert (None if row["class"] == "" else int(row["class"])) == item["class"] == score.klass
        assert row["source"] == item["source"] == score.source
        assert (row["error"] or None) == item["error"] == score.error
        assert int(row["scored_frames"]) == item["scored_frames"] == score.scored_frames
        if score.scored_frames:
            assert _number(row["mpjpe_mm"]) == item["mpjpe_mm"] == score.mpjpe_mm  # exact
            assert _number(row["pck"]) == item["pck"] == score.pck
            assert int(row["episodes"]) == item["episodes"] == score.episodes
            assert _number(row["longest_episode_s"]) == item["longest_episode_s"] == score.longest_episode_s
        else:  # not measured: empty cell, null
            assert row["mpjpe_mm"] == row["pck"] == row["episodes"] == ""
            assert item["mpjpe_mm"] is item["pck"] is item["episodes"] is None


def test_json_tables_count_the_scores(reports):
    scores, paths = reports
    document = json.loads(paths["json"].read_text())
    assert document["thresholds"] == {"grace_s": 0.4, "lost_m": 0.25, "recover_s": 1.5, "pck_m": 0.05}
    assert document["paper_table_i"] == {"class_0": 5, "class_1": 32, "class_2": 63, "phi": 1.58}
    tables = {(t["inputs"], t["movement"]): t for t in document["tables"]}
    for (inputs, movement), table in tables.items():
        mine = [s for s in scores if s.inputs == inputs and movement in ("all", s.movement)]
        rated = [s.klass for s in mine if s.klass is not None]
        counts = Counter(rated)
        assert [table["class_0"], table["class_1"], table["class_2"]] == [counts[0], counts[1], counts[2]]
        assert table["failed"] == sum(s.klass is None for s in mine)
        if rated:
            assert table["phi"] == pytest.approx(sum(rated) / len(rated))
        gt = [s for s in mine if s.klass is not None and s.scored_frames]
        assert table["measured"] == len(gt)
        if gt:
            assert table["mpjpe_mm"] == pytest.approx(np.mean([s.mpjpe_mm for s in gt]))
            assert table["pck"] == pytest.approx(np.mean([s.pck for s in gt]))
        else:
            assert table["mpjpe_mm"] is None and table["pck"] is None
    assert set(tables) == {
        ("3d", "all"), ("3d", "bow"), ("3d", "wave"),
        ("fused", "all"), ("fused", "bow"), ("fused", "clap"), ("fused", "wave"),
        ("manual", "all"), ("manual", "bow"), ("manual", "wave"),
    }
    assert tables[("3d", "all")]["phi"] == pytest.approx(1.0)
    assert tables[("fused", "all")]["phi"] == pytest.approx(5 / 3)


def _markdown_sections(text):
    """{configuration: {"this run": cells, "paper, Table I": cells, movement: cells, ...}}."""
    sections, current, heading = {}, None, None
    for line in text.splitlines():
        if line.startswith("## Input configuration: "):
            current = sections.setdefault(line.removeprefix("## Input configuration: "), {})
        elif line.startswith("## "):
            current = None
        elif line.startswith("### "):
            heading = line[4:]
        elif current is not None and line.startswith("| ") and not line.startswith("| :"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            current.setdefault(heading or "table", []).append(cells)
        if line.startswith("## "):
            heading = None
    return sections


def test_markdown_table_counts_equal_the_scores(reports):
    scores, paths = reports
    text = paths["markdown"].read_text()
    sections = _markdown_sections(text)
    assert list(sections) == ["3d", "fused", "manual"]
    for inputs, section in sections.items():
        header, ours, paper = section["table"]
        assert header[:6] == ["tracking result", "0", "1", "2", "sequences", "phi"]
        assert header[-1] == "PCK@5cm"
        rated = [s.klass for s in scores if s.inputs == inputs and s.klass is not None]
        assert ours[0] == "this run"
        assert [int(c) for c in ours[1:5]] == [rated.count(0), rated.count(1), rated.count(2), len(rated)]
        assert float(ours[5]) == pytest.approx(sum(rated) / len(rated), abs=0.005)
        assert paper[:6] == ["paper, Table I", "5", "32", "63", "100", "1.58"]
        by_movement = {row[0]: row for row in section["By movement"][1:]}
        for movement, row in by_movement.items():
            mine = [s.klass for s in scores if s.inputs == inputs and s.movement == movement
                    and s.klass is not None]
            assert [int(c) for c in row[1:5]] == [mine.count(0), mine.count(1), mine.count(2), len(mine)]
        assert sorted(by_movement) == sorted({s.movement for s in scores if s.inputs == inputs})
        listed = [row[0] for row in section["Sequences"][1:]]
        assert listed == [s.sequence.replace("|", "\\|") for s in scores if s.inputs == inputs]
    assert "| bow | 0 | 0 | 1 | 1 | 2.00 | 40.0 | 0.875 |" in text  # 3d, bow: known figures
    assert "| wave | 0 | 1 | 0 | 1 | 1.00 | – | – |" in text  # labelled: no MPJPE or PCK


def test_markdown_names_the_thresholds_and_lists_failures(reports):
    _, paths = reports
    text = paths["markdown"].read_text()
    for phrase in ("first 0.4 s", "0.25 m", "1.5 s", "0.05 m", "`grace_s`", "`lost_m`", "`recover_s`",
                   "`pck_m`"):
        assert phrase in text
    failures = text.split("## Failed sessions", 1)[1]
    assert "| clap\\|01 | fused | no camera data: the file has neither /tof/depth nor /stereo |" in failures
    assert "| wave_01 | manual |" not in failures
    assert "1 failed session(s)" in text.split("## Input configuration: fused", 1)[1]


def test_reports_of_real_scoring_agree(tmp_path):
    stamps = np.arange(120) / 30.0
    truth = GroundTruth(stamps, np.zeros((120, 16, 3)))
    joints = np.zeros((120, 16, 3))
    joints[40:60, 6, 2] = 0.5  # a left wrist lost for 2/3 s
    score = score_sequence(Track(stamps, joints), truth, CONFIG, sequence="wave_07", movement="wave",
                           subject="", inputs="2d")
    paths = write_reports([score], tmp_path, CONFIG)
    row = next(csv.DictReader(paths["csv"].open(newline="")))
    assert row["class"] == "1" and row["episodes"] == "1"
    assert float(row["longest_episode_s"]) == pytest.approx(20 / 30)
    assert "| this run | 0 | 1 | 0 | 1 | 1.00 |" in paths["markdown"].read_text()


def test_empty_evaluation_still_writes_valid_reports(tmp_path):
    paths = write_reports([], tmp_path, CONFIG)
    assert json.loads(paths["json"].read_text())["sequences"] == []
    assert paths["csv"].read_text() == ",".join(CSV_COLUMNS) + "\n"
    assert "None." in paths["markdown"].read_text()


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    write_reports(mixed_scores()[:2], tmp_path, CONFIG)
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(VoodooError, match="No space left on device"):
        write_reports(mixed_scores(), tmp_path, CONFIG)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


def test_out_dir_that_is_a_file_is_a_one_line_error(tmp_path):
    blocker = tmp_path / "out"
    blocker.write_text("x")
    with pytest.raises(VoodooError, match="cannot write"):
        write_reports(mixed_scores(), blocker, CONFIG)


def test_nan_figures_never_reach_json(tmp_path):
    odd = measured("x", "wave", "3d", 0, float("nan"), 0.0, 1, 3.0)  # tracker output nothing
    paths = write_reports([odd], tmp_path, CONFIG)
    item = json.loads(paths["json"].read_text())["sequences"][0]
    assert item["mpjpe_mm"] is None and item["pck"] == 0.0
    assert not math.isnan(json.loads(paths["json"].read_text())["tables"][0]["pck"])
