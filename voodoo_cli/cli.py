"""The command line: wires the stages together, nothing more.

Every command reads its settings with :func:`voodoo_cli.config.load_config`; bad input reaches
the user as one line on stderr and a non-zero exit code (see :class:`_Commands`).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Optional

import click
import typer
from typer.core import TyperGroup

from voodoo_cli import __version__
from voodoo_cli.config import load_config
from voodoo_cli.errors import VoodooError


class _Commands(TyperGroup):
    """Turns a VoodooError of any command into one line on stderr and its exit code.

    Any other exception is a bug: it too is told in one line (exit code 3), with the full
    traceback only where ``VOODOO_DEBUG`` is set, so that a user's log stays readable.
    """

    def invoke(self, ctx):  # noqa: D102 - click's hook
        try:
            return super().invoke(ctx)
        except VoodooError as error:
            typer.echo(f"voodoo: error: {error}", err=True)
            raise typer.Exit(error.exit_code) from None
        except (typer.Exit, typer.Abort, click.exceptions.ClickException, KeyboardInterrupt):
            raise
        except BrokenPipeError:
            # the reader of our output went away (``voodoo info ... | head``): stop quietly, as
            # Unix tools do, with the shell's code for SIGPIPE; nothing left to flush there
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            raise typer.Exit(141) from None
        except Exception as error:
            if os.environ.get("VOODOO_DEBUG"):
                raise
            first = (str(error).strip().splitlines() or [""])[0]
            typer.echo(f"voodoo: internal error: {type(error).__name__}: {first} "
                       "(a bug; set VOODOO_DEBUG=1 for the traceback)", err=True)
            raise typer.Exit(3) from None


app = typer.Typer(
    cls=_Commands,
    help="Track the 3D posture of a person through recorded robot sensor sessions (VooDoo).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

ConfigOption = typer.Option(None, "--config", "-c", help="YAML settings (see configs/default.yaml).")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"voodoo {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """Track the 3D posture of a person through recorded robot sensor sessions (VooDoo)."""


@app.command()
def info(
    session: Path = typer.Argument(..., help="An MCAP file or a rosbag2 folder."),
    config: Optional[Path] = ConfigOption,
) -> None:
    """Describe a session: topics, cameras, what the tracker would use, ground truth, metadata."""
    from voodoo_cli.recording.info import describe_session

    settings = load_config(config)
    typer.echo(describe_session(session, settings.recording, settings.frontends.background))


InputsOption = typer.Option(
    "fused", "--inputs", "-i",
    help="3d, 2d, fused, or a comma list of sources: tof, stereo, skin2d, skin3d, external.",
)


@app.command()
def track(
    session: Path = typer.Argument(..., help="An MCAP file or a rosbag2 folder."),
    config: Optional[Path] = ConfigOption,
    out: Path = typer.Option(Path("out"), "--out", "-o", help="Folder for tracks.mcap and tracks.csv."),
    inputs: str = InputsOption,
    progress: bool = typer.Option(True, help="Show a progress bar."),
) -> None:
    """Track the person through a session; write tracks.mcap (a ROS 2 bag: Foxglove, RViz) and tracks.csv (pandas)."""
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.pipeline import expected_frames, track_session
    from voodoo_cli.progress import progress_bar
    from voodoo_cli.recording.session import Session

    settings = load_config(config)
    selection = parse_inputs(inputs)
    opened = Session.open(session, settings.recording)
    with progress_bar(f"tracking {session.name}", expected_frames(opened), enabled=progress) as advance:
        summary = track_session(session, settings, out, selection, advance=advance, session=opened)
    residual = f"{summary.mean_residual_m * 1000:.1f} mm" if summary.mean_residual_m == summary.mean_residual_m else "-"
    typer.echo(
        f"tracked {summary.frames} frames ({selection.name}), fit failed in {summary.failed_frames}, "
        f"mean residual {residual}, {summary.frames_per_second:.1f} frames/s "
        f"({summary.realtime_factor:.2f}x real time)"
    )
    if summary.body:
        b = {k: float(v) * 100 for k, v in summary.body.items() if k.endswith("_m")}
        typer.echo(
            f"body {b['height_m']:.0f} cm: shoulders {2 * b['shoulder_width_m']:.1f} cm apart, "
            f"hips {2 * b['hip_width_m']:.1f}, torso {b['torso_length_m']:.1f}, "
            f"arms {b['arm_length_m']:.1f}, legs {b['leg_length_m']:.1f} (voodoo.body in tracks.mcap)")
    typer.echo(f"wrote {summary.tracks} and {summary.csv}")


SchedulerOption = typer.Option(
    None, "--scheduler", help="Run on this Dask cluster (tcp://HOST:8786) instead of this machine's cores.",
)


@app.command()
def evaluate(
    sequences: Path = typer.Argument(..., help="A folder of sessions (*.mcap or ROS 1 *.bag files, rosbag2 folders)."),
    config: Optional[Path] = ConfigOption,
    out: Path = typer.Option(Path("out/evaluation"), "--out", "-o", help="Folder for the reports and tracks."),
    inputs: str = typer.Option(
        "fused", "--inputs", "-i",
        help="Input configurations, comma separated: 3d, 2d, fused, or sources joined by + (tof+skin2d).",
    ),
    workers: Optional[int] = typer.Option(None, "--workers", "-j", help="Worker processes (default: all cores)."),
    scheduler: Optional[str] = SchedulerOption,
    fresh: bool = typer.Option(False, "--fresh", help="Track everything again (default: reuse complete tracks in OUT)."),
    tracks: Optional[Path] = typer.Option(None, "--tracks", help="Reuse the tracks in this folder instead of tracking."),
    labels: Optional[Path] = typer.Option(None, "--labels", help="CSV sequence,class rated by a person (no ground truth needed)."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
) -> None:
    """Score every session against its ground truth: the paper's 0/1/2 table, MPJPE and PCK."""
    from voodoo_cli.evaluation.report import write_reports
    from voodoo_cli.evaluation.runner import evaluate_folder, find_sessions, scores_of_labels
    from voodoo_cli.progress import progress_bar

    settings = load_config(config)
    configurations = [c.strip() for c in inputs.split(",") if c.strip()]
    if not configurations:
        raise VoodooError("--inputs names no input configuration")
    if labels is not None:
        scores = scores_of_labels(sequences, labels, settings, configurations[0])
    else:
        total = len(find_sessions(sequences)) * len(configurations)
        where = f"evaluating on {scheduler}" if scheduler else "evaluating"
        with progress_bar(where, total, unit="sequences", enabled=progress) as advance:
            scores = evaluate_folder(sequences, settings, configurations, out, workers=workers,
                                     scheduler=scheduler, tracks_dir=tracks, fresh=fresh, advance=advance)
    paths = write_reports(scores, out, settings.evaluation)
    failed = sum(s.klass is None for s in scores)
    typer.echo(f"scored {len(scores) - failed} of {len(scores)} runs ({failed} failed)")
    typer.echo(f"wrote {paths['markdown']}, {paths['csv']} and {paths['json']}")


@app.command()
def export(
    tracks: Path = typer.Argument(..., help="tracks.mcap, tracks.csv or the folder voodoo track wrote."),
    bvh: Path = typer.Option(..., "--bvh", help="The BVH file to write (opens in Blender)."),
    config: Optional[Path] = ConfigOption,
) -> None:
    """Export a track as a BVH skeleton and motion (Y up) for Blender."""
    from voodoo_cli.tracks.bvh import export_bvh, limb_joints_of

    if not tracks.exists():
        raise VoodooError(f"no such tracks file or folder: {tracks}")
    export_bvh(tracks, bvh, limb_joints_of(load_config(config).model))
    typer.echo(f"wrote {bvh}")


@app.command()
def synth(
    out_dir: Optional[Path] = typer.Argument(None, help="Folder for <movement>_s<NN>.mcap files (wide set: wide_<NNN>_<movement>.mcap)."),
    movements: Optional[str] = typer.Option(None, "--movements", help="Comma-separated, e.g. wave,bow (default: all ten; the wide set also has walk_toward, walk_in)."),
    subjects: Optional[int] = typer.Option(None, "--subjects", help="First N of the ten subjects."),
    duration: Optional[float] = typer.Option(None, "--duration", help="Seconds per sequence."),
    seed: Optional[int] = typer.Option(None, "--seed", help="Seed of the set (same seed, same files)."),
    workers: Optional[int] = typer.Option(None, "--workers", help="Processes (default: one per core)."),
    scheduler: Optional[str] = SchedulerOption,
    fresh: bool = typer.Option(False, "--fresh", help="Write every file again (default: keep complete ones in OUT)."),
    demo: Optional[Path] = typer.Option(None, "--demo", help="Write the short demo session to this file instead."),
    sequence_set: Optional[str] = typer.Option(None, "--set", help="default (movements x subjects) or wide (head, camera, room, view, start drawn per sequence)."),
    sequences: Optional[int] = typer.Option(None, "--sequences", help="Sequences of the wide set."),
    config: Optional[Path] = ConfigOption,
) -> None:
    """Generate sessions with ground truth: rendered people in a room, seen by ToF and stereo."""
    import dataclasses

    from voodoo_cli.progress import progress_bar
    from voodoo_cli.synth.generate import dataset_jobs, generate_dataset, generate_demo

    settings = load_config(config).synth
    if demo is not None:
        typer.echo(f"wrote {generate_demo(demo, settings)}")
        return
    if out_dir is None:
        raise VoodooError("give an output folder (or --demo PATH)")
    listed = [m.strip() for m in movements.split(",") if m.strip()] if movements else None
    if sequence_set is not None:
        settings = dataclasses.replace(settings, sequence_set=sequence_set)
    if settings.sequence_set == "wide":
        wide = {"movements": listed, "subjects": list(range(subjects)) if subjects else None,
                "duration_s": duration, "sequences": sequences}
        settings = dataclasses.replace(settings, wide=dataclasses.replace(
            settings.wide, **{k: v for k, v in wide.items() if v is not None}))
        listed = subjects = duration = None
    changes = {"movements": listed, "subjects": subjects, "duration_s": duration, "seed": seed}
    settings = dataclasses.replace(settings, **{k: v for k, v in changes.items() if v is not None})
    total = len(dataset_jobs(out_dir, settings))
    with progress_bar(f"generating on {scheduler}" if scheduler else "generating", total, unit="sequences") as advance:
        paths = generate_dataset(out_dir, settings, workers=workers, scheduler=scheduler, fresh=fresh,
                                 on_done=lambda _: advance())
    typer.echo(f"wrote {len(paths)} sequences to {out_dir}")


@app.command()
def render(
    session: Path = typer.Argument(..., help="An MCAP file or a rosbag2 folder."),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the PNG pictures (frame_NNNNNN.png)."),
    tracks: Optional[Path] = typer.Option(None, "--tracks", help="tracks.mcap of this session; tracked here when not given."),
    every: int = typer.Option(1, "--every", help="Draw every K-th frame."),
    video: Optional[Path] = typer.Option(None, "--video", help="Also write the pictures as this .mp4 video."),
    config: Optional[Path] = ConfigOption,
    inputs: str = InputsOption,
    progress: bool = typer.Option(True, help="Show a progress bar."),
) -> None:
    """Draw the model over the sensor data, frame by frame, like the paper's Fig. 4."""
    from voodoo_cli.frontends.inputs import parse_inputs
    from voodoo_cli.pipeline import expected_frames, render_session
    from voodoo_cli.progress import progress_bar
    from voodoo_cli.recording.session import Session

    settings = load_config(config)
    selection = parse_inputs(inputs)
    if tracks is not None and not tracks.exists():
        raise VoodooError(f"no such tracks file: {tracks}")
    opened = Session.open(session, settings.recording)
    with progress_bar(f"rendering {session.name}", expected_frames(opened), enabled=progress) as advance:
        written = render_session(opened, settings, out, selection, every=every, video=video,
                                 tracks=tracks, advance=advance)
    typer.echo(f"wrote {len(written)} pictures to {out}" + (f" and the video {video}" if video else ""))


def main() -> None:
    """Entry point of the ``voodoo`` console script."""
    app()
