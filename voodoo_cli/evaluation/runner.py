"""``voodoo evaluate``: track every session of a folder under each input configuration, in
worker processes here or on a Dask cluster, and score each against its ground truth (or take
the classes a person rated).

Tracks go to ``OUT/tracks/<inputs>/<sequence>/tracks.mcap``; ``--tracks DIR`` reuses a folder of
the same layout (or ``DIR/<sequence>/tracks.mcap`` for a single configuration). A run into an
``OUT`` that holds complete tracks of the same voodoo and settings (``OUT/tracks/voodoo-run.json``)
tracks only the rest.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from voodoo_cli.cluster import one_line, resume_record, run_tasks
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


#: Where ``OUT/tracks`` records the voodoo and settings that made its tracks (see resume).
TRACKS_RECORD = "voodoo-run.json"
#: Settings that do not change a track (scored, drawn or generated after it).
_NOT_TRACKING = ("evaluation", "render", "synth")


@dataclass(frozen=True)
class _Task:
    session: Path
    inputs: str  #: the selection's name (parse_inputs reads it back)
    tracks: Path  #: tracks.mcap to write (or reuse)
    reuse: bool


def _names(task: _Task) -> dict[str, str]:
    """The row names of a task, movement and subject from the session's metadata where known."""
    from voodoo_cli.frontends.inputs import parse_inputs

    return dict(sequence=sequence_name(task.session), movement=UNKNOWN, subject="",
                inputs=parse_inputs(task.inputs).name)


def _run(task: _Task, config: Config) -> SequenceScore:
    """Track (unless reused) and score one session; every failure becomes a failed row."""
    from voodoo_cli.atomic import remove_temporaries
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.pipeline import track_session
    from voodoo_cli.recording.session import Session
    from voodoo_cli.tracks.reader import read_track

    inputs = parse_inputs(task.inputs)
    names = _names(task)
    try:
        session = Session.open(task.session, config.recording)
        names.update(movement=session.sequence.get("movement") or UNKNOWN,
                     subject=session.sequence.get("subject", ""))
        if not session.has_ground_truth:
            raise VoodooError("the session has no ground truth (/ground_truth/tf); rate it with --labels")
        if not task.reuse:
            for left in (task.tracks, task.tracks.with_suffix(".csv")):  # by a killed worker
                remove_temporaries(left)
            track_session(task.session, config, task.tracks.parent, inputs, session=session)
        elif not task.tracks.is_file():
            raise VoodooError(f"no tracks to reuse at {task.tracks}")
        return score_sequence(read_track(task.tracks), ground_truth_of(session), config.evaluation, **names)
    except VoodooError as error:
        return failed_score(**names, error=one_line(error))
    except Exception as error:  # a bug in one session must not stop the others
        return failed_score(**names, error=f"internal error: {type(error).__name__}: {one_line(error)}")


def _lost(task: _Task, message: str, config: Config) -> SequenceScore:
    """The failed row of a task that never finished (its worker died on every try)."""
    from voodoo_cli.recording.session import Session

    names = _names(task)
    try:
        sequence = Session.open(task.session, config.recording).sequence
        names.update(movement=sequence.get("movement") or UNKNOWN, subject=sequence.get("subject", ""))
    except VoodooError:
        pass
    return failed_score(**names, error=message)


def track_complete(tracks: Path) -> bool:
    """Whether ``tracks`` (tracks.mcap) and its tracks.csv are both there: each is renamed into
    place only when whole, the CSV last."""
    return Path(tracks).is_file() and Path(tracks).with_suffix(".csv").is_file()


def evaluate_folder(
    folder: Path,
    config: Config,
    inputs: list[str],
    out_dir: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    tracks_dir: Path | None = None,
    fresh: bool = False,
    advance: Callable[[int], None] | None = None,
) -> list[SequenceScore]:
    """Scores of every session x input configuration, in session order then configuration order.

    Tasks run on this machine (``workers`` processes) or on the Dask cluster at ``scheduler``
    (voodoo_cli.cluster). Resume: a track that an earlier run into the same ``out_dir`` finished
    with the same voodoo and tracking settings is scored again, not tracked again; ``fresh``
    removes those tracks and tracks everything. ``advance(1)`` as each task finishes.
    """
    from voodoo_cli.frontends.inputs import parse_inputs

    if fresh and tracks_dir is not None:
        raise VoodooError("--fresh tracks everything again and --tracks reuses tracks: give one of them")
    sessions = find_sessions(folder)
    selections = [parse_inputs(text) for text in inputs]
    targets = []
    for selection in selections:
        for session in sessions:
            name = sequence_name(session)
            if tracks_dir is None:
                tracks = Path(out_dir) / "tracks" / selection.name / name / "tracks.mcap"
            else:
                nested = Path(tracks_dir) / selection.name / name / "tracks.mcap"
                flat = Path(tracks_dir) / name / "tracks.mcap"
                tracks = nested if nested.is_file() or len(selections) > 1 else flat
            targets.append((session, selection.name, tracks))
    if tracks_dir is not None:
        reuse = [True] * len(targets)
    else:
        settings = {k: v for k, v in dataclasses.asdict(config).items() if k not in _NOT_TRACKING}
        resumable = resume_record(Path(out_dir) / "tracks" / TRACKS_RECORD, settings, fresh=fresh)
        reuse = [resumable and track_complete(tracks) for _, _, tracks in targets]
        for (_, _, tracks), kept in zip(targets, reuse):
            if not kept:  # a track of other settings must not survive into a later resume
                tracks.unlink(missing_ok=True)
                tracks.with_suffix(".csv").unlink(missing_ok=True)
    tasks = [_Task(session, selection, tracks, kept)
             for (session, selection, tracks), kept in zip(targets, reuse)]
    names = [f"{task.inputs}/{sequence_name(task.session)}" for task in tasks]
    return run_tasks(_run, tasks, names, config, scheduler=scheduler, workers=workers,
                     failed=lambda task, message: _lost(task, message, config),
                     on_done=(lambda i, score: advance(1)) if advance else None)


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
