"""``voodoo evaluate``: track every session of a folder under each input configuration, in
worker processes, and score each against its ground truth (or take the classes a person rated).

Tracks go to ``OUT/tracks/<inputs>/<sequence>/tracks.mcap``; ``--tracks DIR`` reuses a folder of
the same layout (or ``DIR/<sequence>/tracks.mcap`` for a single configuration).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from voodoo_cli.config import Config
from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.labels import read_labels, scores_from_labels
from voodoo_cli.evaluation.scoring import GroundTruth, SequenceScore, failed_score, score_sequence

UNKNOWN = "unknown"


def find_sessions(folder: Path) -> list[Path]:
    """The sessions of ``folder``: its ``*.mcap`` files, ROS 1 ``*.bag`` files and rosbag2
    folders, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise VoodooError(f"not a folder of sessions: {folder}")
    found = [p for p in folder.iterdir() if (p.is_file() and p.suffix in (".mcap", ".bag"))
             or (p.is_dir() and (p / "metadata.yaml").is_file())]
    if not found:
        raise VoodooError(f"no sessions (*.mcap or *.bag files or rosbag2 folders) in {folder}")
    return sorted(found, key=lambda p: p.name)


def sequence_name(session_path: Path) -> str:
    return Path(session_path).stem if Path(session_path).is_file() else Path(session_path).name


def ground_truth_of(session) -> GroundTruth:
    """The session's ``/ground_truth/tf`` as arrays (G,) and (G, 16, 3), NaN for absent joints."""
    stamps_ns, joints = session.ground_truth_arrays()
    return GroundTruth(stamps_ns * 1e-9, joints)


@dataclass(frozen=True)
class _Task:
    session: Path
    inputs: str  #: the selection's name (parse_inputs reads it back)
    tracks: Path  #: tracks.mcap to write (or reuse)
    reuse: bool
    config: Config


def _one_line(error: BaseException) -> str:
    text = str(error).strip().splitlines()
    return text[0] if text else type(error).__name__


def _run(task: _Task) -> SequenceScore:
    """Track (unless reused) and score one session; every failure becomes a failed row."""
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.pipeline import track_session
    from voodoo_cli.recording.session import Session
    from voodoo_cli.tracks.reader import read_track

    inputs = parse_inputs(task.inputs)
    names = dict(sequence=sequence_name(task.session), movement=UNKNOWN, subject="", inputs=inputs.name)
    try:
        session = Session.open(task.session, task.config.recording)
        names.update(movement=session.sequence.get("movement") or UNKNOWN,
                     subject=session.sequence.get("subject", ""))
        if not session.has_ground_truth:
            raise VoodooError("the session has no ground truth (/ground_truth/tf); rate it with --labels")
        if not task.reuse:
            track_session(task.session, task.config, task.tracks.parent, inputs, session=session)
        elif not task.tracks.is_file():
            raise VoodooError(f"no tracks to reuse at {task.tracks}")
        return score_sequence(read_track(task.tracks), ground_truth_of(session), task.config.evaluation, **names)
    except VoodooError as error:
        return failed_score(**names, error=_one_line(error))
    except Exception as error:  # a bug in one session must not stop the others
        return failed_score(**names, error=f"internal error: {type(error).__name__}: {_one_line(error)}")


def _quiet_worker() -> None:
    """One thread per worker: the workers already use every core."""
    import cv2

    cv2.setNumThreads(1)


def evaluate_folder(
    folder: Path,
    config: Config,
    inputs: list[str],
    out_dir: Path,
    *,
    workers: int | None = None,
    tracks_dir: Path | None = None,
    advance: Callable[[int], None] | None = None,
) -> list[SequenceScore]:
    """Scores of every session x input configuration, in session order then configuration order."""
    from voodoo_cli.frontends.inputs import parse_inputs

    sessions = find_sessions(folder)
    selections = [parse_inputs(text) for text in inputs]
    tasks = []
    for selection in selections:
        for session in sessions:
            name = sequence_name(session)
            if tracks_dir is None:
                tracks = Path(out_dir) / "tracks" / selection.name / name / "tracks.mcap"
            else:
                nested = Path(tracks_dir) / selection.name / name / "tracks.mcap"
                flat = Path(tracks_dir) / name / "tracks.mcap"
                tracks = nested if nested.is_file() or len(selections) > 1 else flat
            tasks.append(_Task(session, selection.name, tracks, tracks_dir is not None, config))
    workers = max(1, min(workers or multiprocessing.cpu_count(), len(tasks)))
    results: dict[int, SequenceScore] = {}
    if workers == 1:
        for i, task in enumerate(tasks):
            results[i] = _run(task)
            if advance:
                advance(1)
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(workers, mp_context=context, initializer=_quiet_worker) as pool:
            futures = {pool.submit(_run, task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                if advance:
                    advance(1)
    return [results[i] for i in range(len(tasks))]


def scores_of_labels(folder: Path, labels_path: Path, config: Config, inputs: str) -> list[SequenceScore]:
    """Rows from a labels file (``sequence,class``) for the sessions of ``folder``."""
    from voodoo_cli.recording.session import Session

    labels = read_labels(labels_path)
    sequences = {}
    for session_path in find_sessions(folder):
        try:
            sequences[sequence_name(session_path)] = Session.open(session_path, config.recording).sequence
        except VoodooError:
            sequences[sequence_name(session_path)] = {}
    return scores_from_labels(labels, sequences, inputs)
