"""evaluate and synth on a real Dask LocalCluster (two worker processes): the same table as the
local path, a worker killed mid-session, resume, and the version check.

The sessions are tiny (1 s, 20 frames) so that the whole file stays well under a minute of CPU.
"""

from __future__ import annotations

import dataclasses
import os
import signal
import threading
from pathlib import Path

import cloudpickle
import dask
import pytest
from distributed import Client, LocalCluster, WorkerPlugin
from typer.testing import CliRunner

import voodoo_cli.cluster as cluster
from voodoo_cli.cli import app
from voodoo_cli.config import Config
from voodoo_cli.errors import VoodooError
from voodoo_cli.evaluation.report import csv_text
from voodoo_cli.evaluation.runner import TRACKS_RECORD, evaluate_folder
from voodoo_cli.recording.session import Session
from voodoo_cli.synth.config import SynthConfig
from voodoo_cli.synth.generate import generate_dataset, generate_session

# The plugins below run on the workers: ship them by value, whatever name pytest gave this module.
cloudpickle.register_pickle_by_value(__import__(__name__))

SEQUENCES = (("wave", 0, 0), ("bow", 1, 2), ("clap", 2, 4))
INPUTS = ["3d"]


@pytest.fixture(scope="module")
def sequences(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("sequences")
    config = dataclasses.replace(SynthConfig(), duration_s=1.0)
    for movement, subject, seed in SEQUENCES:
        generate_session(folder / f"{movement}_s{subject:02d}.mcap", movement, subject, seed=seed, config=config)
    return folder


@pytest.fixture(scope="module")
def local_table(sequences, tmp_path_factory) -> str:
    """The table of the local path (a pool of two processes), to compare the cluster's with.

    Not this process: numpy came in here with dask before voodoo could make BLAS one thread,
    and a threaded BLAS sums in another order (the last digits of MPJPE differ)."""
    out = tmp_path_factory.mktemp("local")
    return csv_text(evaluate_folder(sequences, Config(), INPUTS, out, workers=2))


@pytest.fixture(scope="module")
def client():
    # One retry for a task whose worker dies, one task per worker at a time (README's scheduler).
    with dask.config.set({"distributed.scheduler.allowed-failures": 1,
                          "distributed.scheduler.worker-saturation": 1.0}):
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                          dashboard_address=None) as local, Client(local, set_as_default=False) as client:
            # not the default client: voodoo's own client must work without one (as in the CLI)
            yield client


def _tracks(out: Path) -> dict[str, tuple[int, int]]:
    """(inode, mtime in ns) of every track file under ``out``."""
    return {str(p.relative_to(out)): (p.stat().st_ino, p.stat().st_mtime_ns)
            for p in sorted((out / "tracks").rglob("tracks.*"))}


class KillOnStart(WorkerPlugin):
    """Kills its worker's process ``delay_s`` after a task whose key holds ``needle`` starts
    executing: the first such start in the whole cluster only (a marker file taken with O_EXCL
    decides), or every one with ``every``. Each kill appends the key and pid to the marker."""

    def __init__(self, marker: Path, needle: str = "voodoo-3d/", every: bool = False, delay_s: float = 0.3):
        self.marker, self.needle, self.every, self.delay_s = str(marker), needle, every, delay_s

    def transition(self, key, start, finish, **kwargs):
        if finish != "executing" or self.needle not in str(key):
            return
        try:
            fd = os.open(self.marker, os.O_WRONLY | os.O_APPEND | os.O_CREAT | (0 if self.every else os.O_EXCL))
        except FileExistsError:
            return
        os.write(fd, f"{key} {os.getpid()}\n".encode())
        os.close(fd)
        threading.Timer(self.delay_s, os.kill, (os.getpid(), signal.SIGKILL)).start()


def _with_plugin(client, plugin, run):
    client.register_plugin(plugin, name="kill")
    try:
        return run()
    finally:
        client.unregister_worker_plugin("kill")
        # the nannies restart the killed workers (slowly on a busy machine)
        client.wait_for_workers(2, timeout=600)


def test_cluster_gives_the_local_table_and_counts_every_task(sequences, local_table, client, tmp_path):
    address = client.scheduler.address
    done = []
    scores = evaluate_folder(sequences, Config(), INPUTS, tmp_path, scheduler=address, advance=done.append)
    assert csv_text(scores) == local_table
    assert len(done) == len(SEQUENCES)
    assert all(s.klass is not None for s in scores), [s.error for s in scores]

    # resumed: nothing tracked again, same table
    before = _tracks(tmp_path)
    assert len(before) == 2 * len(SEQUENCES)
    assert csv_text(evaluate_folder(sequences, Config(), INPUTS, tmp_path, scheduler=address)) == local_table
    assert _tracks(tmp_path) == before

    # a track cut by a killed worker (its CSV never renamed into place, a temporary left):
    # only that one is tracked again, and the temporary goes
    cut = tmp_path / "tracks" / "3d" / "bow_s01"
    (cut / "tracks.csv").unlink()
    stale = cut / ".tracks.csv.123-abcd.part"
    stale.write_text("half")
    assert csv_text(evaluate_folder(sequences, Config(), INPUTS, tmp_path, scheduler=address)) == local_table
    after = _tracks(tmp_path)
    changed = {name for name in after if after[name] != before.get(name)}
    assert changed == {"tracks/3d/bow_s01/tracks.mcap", "tracks/3d/bow_s01/tracks.csv"}
    assert not stale.exists()


def test_other_settings_refuse_to_resume_and_fresh_starts_over(sequences, tmp_path):
    table = csv_text(evaluate_folder(sequences, Config(), INPUTS, tmp_path, workers=1))
    before = _tracks(tmp_path)
    other = Config()
    other.tracker = dataclasses.replace(other.tracker, max_iterations=other.tracker.max_iterations + 1)
    with pytest.raises(VoodooError, match="tracker.max_iterations.*--fresh"):
        evaluate_folder(sequences, other, INPUTS, tmp_path, workers=1)
    # evaluation thresholds only change the scoring: the tracks are reused
    scored = Config()
    scored.evaluation = dataclasses.replace(scored.evaluation, lost_m=0.3)
    evaluate_folder(sequences, scored, INPUTS, tmp_path, workers=1)
    assert _tracks(tmp_path) == before
    assert csv_text(evaluate_folder(sequences, Config(), INPUTS, tmp_path, workers=1, fresh=True)) == table
    after = _tracks(tmp_path)
    assert all(after[name][1] > before[name][1] for name in before)
    assert (tmp_path / "tracks" / TRACKS_RECORD).is_file()


def test_a_worker_killed_mid_session_costs_one_retry(sequences, local_table, client, tmp_path):
    marker = tmp_path / "killed"
    scores = _with_plugin(client, KillOnStart(marker), lambda: evaluate_folder(
        sequences, Config(), INPUTS, tmp_path / "out", scheduler=client.scheduler.address))
    key, pid = marker.read_text().split()
    assert key.startswith("voodoo-3d/")
    with pytest.raises(ProcessLookupError):
        os.kill(int(pid), 0)  # that worker is gone
    assert csv_text(scores) == local_table


def test_a_session_that_kills_every_worker_is_a_failed_row(sequences, local_table, client, tmp_path):
    marker = tmp_path / "killed"
    scores = _with_plugin(client, KillOnStart(marker, needle="clap_s02", every=True), lambda: evaluate_folder(
        sequences, Config(), INPUTS, tmp_path / "out", scheduler=client.scheduler.address))
    assert len(marker.read_text().splitlines()) == 2  # the first try and its one retry
    rows = {s.sequence: s for s in scores}
    assert rows["clap_s02"].klass is None
    assert "died on each of 2 tries" in rows["clap_s02"].error
    assert rows["clap_s02"].movement == "clap"
    local = {line.split(",")[0]: line for line in local_table.splitlines()}
    ours = {line.split(",")[0]: line for line in csv_text(scores).splitlines()}
    assert ours["wave_s00"] == local["wave_s00"] and ours["bow_s01"] == local["bow_s01"]


def _pretend(identity: str | None) -> None:
    """On a worker: report another voodoo (None: the real one again)."""
    if identity is None:
        cluster.voodoo_identity = cluster._real_identity
    else:
        cluster._real_identity = getattr(cluster, "_real_identity", cluster.voodoo_identity)
        cluster.voodoo_identity = lambda: identity


def test_a_worker_of_another_voodoo_is_refused_before_any_task(sequences, client, tmp_path):
    odd = sorted(client.scheduler_info()["workers"])[0]
    client.run(_pretend, "0.0.9+0123456789ab", workers=[odd])
    try:
        with pytest.raises(VoodooError, match=f"worker {odd} runs voodoo 0.0.9\\+0123456789ab, this is"):
            evaluate_folder(sequences, Config(), INPUTS, tmp_path, scheduler=client.scheduler.address)
    finally:
        client.run(_pretend, None, workers=[odd])
    assert not list(tmp_path.rglob("tracks.mcap"))
    # a worker that joins later checks each task itself
    with pytest.raises(cluster.WorkerMismatch, match="0.0.9"):
        cluster._run_checked(_die_once, "never", "run", "0.0.9+0123456789ab")


@pytest.mark.parametrize("args, needle", [
    (["--scheduler", "tcp://127.0.0.1:1"], "cannot reach the Dask scheduler at tcp://127.0.0.1:1"),
    (["--scheduler", "http://host:8786"], "not a Dask scheduler address"),
    (["--fresh", "--tracks", "."], "--fresh"),
])
def test_cluster_options_fail_in_one_line(sequences, tmp_path, args, needle):
    result = CliRunner().invoke(app, ["evaluate", str(sequences), "-o", str(tmp_path), "--no-progress", *args])
    assert result.exit_code == 2, result.output
    assert result.output.strip().splitlines() == [result.output.strip()]
    assert needle in result.output and "Traceback" not in result.output


def test_synth_on_the_cluster_resumes_and_keeps_complete_files(client, tmp_path):
    config = SynthConfig(movements=["wave"], subjects=3, duration_s=0.3)
    done = []
    paths = generate_dataset(tmp_path, config, scheduler=client.scheduler.address, on_done=done.append)
    assert [p.name for p in paths] == ["wave_s00.mcap", "wave_s01.mcap", "wave_s02.mcap"]
    assert sorted(done) == paths
    assert all(Session.open(p).sequence["movement"] == "wave" for p in paths)
    first = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in paths}
    # a killed worker's half file and a lost one: only that one is written again, the same bytes
    paths[1].unlink()
    stale = tmp_path / ".wave_s01.mcap.99-beef.part"
    stale.write_bytes(b"half")
    generate_dataset(tmp_path, config, scheduler=client.scheduler.address)
    assert not stale.exists()
    again = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns, p.read_bytes()) for p in paths}
    assert again["wave_s00.mcap"] == first["wave_s00.mcap"] and again["wave_s02.mcap"] == first["wave_s02.mcap"]
    assert again["wave_s01.mcap"][2] == first["wave_s01.mcap"][2]
    assert again["wave_s01.mcap"][1] > first["wave_s01.mcap"][1]
    with pytest.raises(VoodooError, match="duration_s.*--fresh"):
        generate_dataset(tmp_path, dataclasses.replace(config, duration_s=0.2), workers=1)


def _die_once(marker: str, common: str) -> str:
    """In a local pool worker: the first call anywhere kills its own process."""
    try:
        os.close(os.open(marker, os.O_WRONLY | os.O_CREAT | os.O_EXCL))
    except FileExistsError:
        return f"ran with {common}"
    os.kill(os.getpid(), signal.SIGKILL)


def test_a_dead_local_worker_process_costs_one_more_pool(tmp_path):
    marker = str(tmp_path / "died")
    results = cluster.run_tasks(_die_once, [marker] * 3, ["a", "b", "c"], "settings", workers=2)
    assert results == ["ran with settings"] * 3
    assert os.path.exists(marker)
