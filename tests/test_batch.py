"""`bones batch` on a LocalCluster over a generated library of 220 small BVH files (three
rigs, 10 corrupt files): conversion equal to single-file `bones convert`, bad files as report
rows, a worker killed mid-batch, resuming, the features dataset against forward kinematics
written here in NumPy from the BVH text, info, validate and thumbnails.

One cluster of two worker processes serves the whole module.
"""

from __future__ import annotations

import os
import signal
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import cloudpickle
import numpy as np
import pytest

pytest.importorskip("distributed")
pytest.importorskip("pyarrow")

import pyarrow.parquet as pq
from distributed import Client, LocalCluster

import bones.batch
from bones.batch import engine
from bones.batch.inputs import discover
from bones.batch.jobs import ConvertJob, Job, make_job
from bones.batch.manifest import Manifest
from bones.batch.sample_library import RIGS, write_library
from bones.cli.app import main

GOOD, BAD = 210, 10

cloudpickle.register_pickle_by_value(__import__(__name__))


@pytest.fixture(scope="module")
def library(tmp_path_factory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("library")
    files = write_library(root, GOOD, BAD, seed=17)
    return {"root": root, **files}


@pytest.fixture(scope="module")
def client():
    cluster = bones.batch.local_cluster(2)
    with Client(cluster) as c:
        yield c
    cluster.close()


def by_rel(report) -> dict[str, dict[str, Any]]:
    return {r["rel"]: r for r in report.rows}


# --- convert ------------------------------------------------------------------------------

def test_convert_library_matches_single_file_convert(library, client, tmp_path):
    out = tmp_path / "out"
    report = bones.batch.run("convert", [library["root"]], out, client=client, to="json")
    assert report.counts == {"files": GOOD + BAD, "ok": GOOD, "error": BAD, "skipped": 0}
    rows = by_rel(report)
    root = library["root"]
    for path in library["bad"]:
        row = rows[str(path.relative_to(root))]
        assert row["status"] == "error" and row["error"] == "FormatError"
        assert str(path) in row["message"]
        assert not (out / path.relative_to(root)).with_suffix(".json").exists()
    single = tmp_path / "single"
    single.mkdir()
    for k, path in enumerate(library["good"]):
        rel = path.relative_to(root)
        assert rows[str(rel)]["status"] == "ok"
        expected = single / f"{k}.json"
        assert main(["convert", str(path), str(expected)]) == 0
        assert (out / rel).with_suffix(".json").read_bytes() == expected.read_bytes(), rel
    # the report on disk says the same
    csv_rows = (out / "report.csv").read_text().splitlines()
    assert len(csv_rows) == GOOD + BAD + 1 and csv_rows[0].startswith("file,rel,status")
    assert sum(",FormatError," in line for line in csv_rows) == BAD


# --- a worker that dies --------------------------------------------------------------------

@dataclass(frozen=True)
class KillingConvert(ConvertJob):
    """convert, except that the file `victim` ends the worker process running it: every
    time, or only the first time (while `marker` does not exist yet)."""

    name: ClassVar[str] = "convert"
    victim: str = ""
    marker: str = ""
    always: bool = False

    def run_file(self, item, out_dir):
        if str(item.path) == self.victim and (self.always or not os.path.exists(self.marker)):
            with open(self.marker, "a") as f:
                f.write(f"{os.getpid()}\n")
            os.kill(os.getpid(), signal.SIGKILL)
        return super().run_file(item, out_dir)


def test_a_worker_killed_mid_batch_costs_only_its_task(library, client, tmp_path):
    files = library["good"][:40]
    victim = files[17]
    marker = tmp_path / "killed"
    job = KillingConvert(to="json", victim=str(victim), marker=str(marker))
    report = bones.batch.run(job, [str(p) for p in files], tmp_path / "out", client=client,
                             group_files=8)
    assert marker.exists(), "the worker was never killed"
    killed_pid = marker.read_text().split()[0]
    assert report.counts["ok"] == len(files) and report.counts["error"] == 0
    row = by_rel(report)[victim.name]
    assert row["worker"].rsplit(":", 1)[1] != killed_pid      # done again by another process
    assert (tmp_path / "out" / victim.name).with_suffix(".json").exists()


def test_a_file_that_always_kills_its_worker_is_one_error_row(library, client, tmp_path):
    files = library["good"][40:52]
    victim = files[5]
    job = KillingConvert(to="json", victim=str(victim), marker=str(tmp_path / "killed"),
                         always=True)
    report = bones.batch.run(job, [str(p) for p in files], tmp_path / "out", client=client,
                             group_files=len(files))
    rows = by_rel(report)
    assert rows[victim.name]["status"] == "error"
    assert rows[victim.name]["error"] == "KilledWorker"
    assert report.counts["ok"] == len(files) - 1
    # the group died twice, then each file ran on its own task (the victim twice more,
    # taking down whatever its worker held besides), then the files whose worker died ran
    # alone: the victim twice more, the others to completion
    assert len((tmp_path / "killed").read_text().split()) == 6


def test_files_whose_worker_a_neighbour_killed_run_again_alone(library, client, tmp_path):
    files = library["good"][60:72]
    victim = files[3]
    job = KillingConvert(to="json", victim=str(victim), marker=str(tmp_path / "killed"),
                         always=True)
    groups = engine.group_inputs(discover([str(p) for p in files]), max_files=1)
    tasks = engine.Tasks(client, job, groups, tmp_path / "out", None)
    rows = {Path(r["file"]).name: r for r in tasks.rows()}
    assert sorted(rows) == sorted(p.name for p in files)
    assert rows[victim.name]["error"] == "KilledWorker"
    assert all(r["status"] == "ok" for name, r in rows.items() if name != victim.name)


def test_rows_of_a_task_whose_worker_died_after_it_finished_still_arrive(library, client,
                                                                        tmp_path):
    files = library["good"][80:84]
    groups = engine.group_inputs(discover([str(p) for p in files]), max_files=2)
    tasks = engine.Tasks(client, make_job("info"), groups, None, None)
    first = next(iter(tasks.pending))
    first.result(timeout=60)                  # finished, its rows held by one worker
    holder = next(iter(client.who_has([first])[first.key]))
    pid = client.run(os.getpid, workers=[holder])[holder]
    os.kill(pid, signal.SIGKILL)
    rows = list(tasks.rows())
    assert sorted(Path(r["file"]).name for r in rows) == sorted(p.name for p in files)
    assert all(r["status"] == "ok" for r in rows)
    assert not tasks.pending


def test_a_result_lost_twice_is_one_error_row_per_file(library, client, monkeypatch):
    files = library["good"][84:90]
    groups = engine.group_inputs(discover([str(p) for p in files]), max_files=3)

    def lost(self, future):
        raise engine.LostResultError(future.key)

    monkeypatch.setattr(engine.Tasks, "_result", lost)
    tasks = engine.Tasks(client, make_job("info"), groups, None, None)
    rows = list(tasks.rows())
    assert sorted(Path(r["file"]).name for r in rows) == sorted(p.name for p in files)
    for row in rows:
        assert row["status"] == "error" and row["error"] == "LostResult"
        assert row["file"] in row["message"] and "lost twice" in row["message"]
    assert tasks.submitted == 2 * len(groups)       # each group ran once more, no more


def test_a_cluster_left_without_workers_stops_the_batch_with_an_error(library):
    cluster = LocalCluster(n_workers=0, processes=False, dashboard_address=":0")
    with Client(cluster) as c:
        groups = engine.group_inputs(discover([str(p) for p in library["good"][:3]]))
        tasks = engine.Tasks(c, make_job("info"), groups, None, None, no_worker_limit=2.0)
        started = time.monotonic()
        with pytest.raises(RuntimeError, match="no worker for 2 s; 3 files were not run"):
            list(tasks.rows())
        assert 2.0 <= time.monotonic() - started < 30.0
        tasks.cancel()
    cluster.close()


# --- resume --------------------------------------------------------------------------------

def test_an_interrupted_batch_resumes_where_it_stopped(library, client, tmp_path):
    folder = library["root"] / "part001"
    total = len(list(folder.glob("*.bvh")))
    out = tmp_path / "out"
    seen = []

    def interrupt(row):
        seen.append(row)
        if len(seen) == 20:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        bones.batch.run("convert", [folder], out, client=client, to="json", group_files=4,
                        on_row=interrupt)
    recorded = len(Manifest(out).finished())
    assert 0 < recorded <= 20 < total
    again = bones.batch.run("convert", [folder], out, client=client, to="json")
    assert again.counts == {"files": total, "ok": total - recorded, "error": 0,
                            "skipped": recorded}
    assert all((out / r["rel"]).with_suffix(".json").exists() for r in again.rows)
    done = bones.batch.run("convert", [folder], out, to="json")    # needs no cluster
    assert done.counts["skipped"] == total and done.workers == 0

    changed = sorted(folder.glob("*.bvh"))[3]
    original = changed.read_text()
    try:
        changed.write_text(original.replace("Frame Time: ", "Frame Time: 0", 1))
        third = bones.batch.run("convert", [folder], out, client=client, to="json")
    finally:
        changed.write_text(original)
    assert third.counts["skipped"] == total - 1
    assert by_rel(third)[changed.name]["status"] == "ok"
    # other options are other work
    as_bvh = bones.batch.run("convert", [folder], out, client=client, to="bvh")
    assert as_bvh.counts["skipped"] == 0 and as_bvh.counts["ok"] == total


# --- features ------------------------------------------------------------------------------

def rotation(axis: str, degrees: np.ndarray) -> np.ndarray:
    """(F, 3, 3) rotations about one axis."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    m = np.zeros((len(a), 3, 3))
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    k = 3 - i - j
    m[:, k, k] = 1
    m[:, i, i], m[:, i, j], m[:, j, i], m[:, j, j] = c, -s, s, c
    return m


def reference_positions(rig, text: str) -> tuple[dict[str, np.ndarray], float]:
    """World positions (F, 3) of every joint and end site, by name, from the BVH text's
    MOTION numbers and the rig's offsets: BVH's rule, rotations composed in channel order."""
    lines = text.split("MOTION\n", 1)[1].splitlines()
    frame_time = float(lines[1].split(":")[1])
    values = np.loadtxt(lines[2:], ndmin=2)
    frames = len(values)
    world_r, world_t, out = {}, {}, {}
    for j, name in enumerate(rig.names):
        angles = values[:, 6 + 3 * (j - 1):9 + 3 * (j - 1)] if j else values[:, 3:6]
        local_r = np.tile(np.eye(3), (frames, 1, 1))
        for axis, column in zip(rig.order, angles.T, strict=True):
            local_r = local_r @ rotation(axis, column)
        local_t = np.asarray(rig.offsets[j], float) + (values[:, :3] if j == 0 else 0.0)
        p = rig.parents[j]
        if p < 0:
            world_r[j], world_t[j] = local_r, np.broadcast_to(local_t, (frames, 3))
        else:
            world_t[j] = world_t[p] + np.einsum("fab,fb->fa", world_r[p],
                                                np.broadcast_to(local_t, (frames, 3)))
            world_r[j] = world_r[p] @ local_r
        out[name] = world_t[j]
        if j in rig.ends:
            out[f"{name}_End"] = world_t[j] + world_r[j] @ np.asarray(rig.ends[j], float)
    return out, frame_time


def test_features_dataset_schema_and_values(library, client, tmp_path):
    files = library["good"][:30]
    report = bones.batch.run("features", [str(p) for p in files], tmp_path / "feat",
                             client=client)
    assert report.counts["ok"] == len(files)
    parts = sorted((tmp_path / "feat" / "features").glob("*.parquet"))
    assert len(parts) == len(files)
    schema = pq.read_schema(parts[0])
    types = {n: str(schema.field(n).type) for n in schema.names}
    assert types == {"file": "dictionary<values=string, indices=int32, ordered=0>",
                     "clip": "dictionary<values=string, indices=int32, ordered=0>",
                     "frame": "int32", "time": "double",
                     "joint": "dictionary<values=string, indices=int32, ordered=0>",
                     "joint_index": "int32", "parent": "int32",
                     **dict.fromkeys(("x", "y", "z", "vx", "vy", "vz", "speed"), "float"),
                     "foot": "bool", "contact": "bool"}
    frame = report.features()
    assert set(frame["file"].astype(str)) == {p.name for p in files}
    stats = report.stats_frame().set_index("file")
    rigs = {r.name: r for r in RIGS}
    for path in files:
        rig = rigs[path.name.split("_")[0]]
        expected, frame_time = reference_positions(rig, path.read_text())
        mine = frame[frame["file"] == path.name]
        n_frames = len(next(iter(expected.values())))
        assert len(mine) == n_frames * len(expected)
        assert stats.loc[path.name, "frames"] == n_frames
        for name, xyz in expected.items():
            got = mine[mine["joint"] == name].sort_values("frame")
            np.testing.assert_allclose(got[["x", "y", "z"]].to_numpy(), xyz, atol=2e-3,
                                       err_msg=f"{path.name} {name}")
            velocity = np.gradient(xyz, np.arange(n_frames) * frame_time, axis=0)
            np.testing.assert_allclose(got[["vx", "vy", "vz"]].to_numpy(), velocity,
                                       rtol=1e-4, atol=0.05, err_msg=f"{path.name} {name}")
        # the contact rule of bones.batch.features, from the reference positions
        feet = sorted(set(mine.loc[mine["foot"], "joint"].astype(str)))
        assert feet == {"biped": ["LeftFoot", "LeftFoot_End", "RightFoot", "RightFoot_End"],
                        "arm": ["Wrist_End"], "chain": []}[rig.name]    # by name, else low leaves
        if not feet:
            assert not mine["contact"].any()
            continue
        rest_y = [p[1] for p in reference_rest(rig).values()]
        height = max(rest_y) - min(rest_y)
        ys = np.stack([expected[f][:, 1] for f in feet], axis=1)
        speeds = np.stack([np.linalg.norm(np.gradient(expected[f], frame_time, axis=0),
                                          axis=1) for f in feet], axis=1)
        touch = (ys - ys.min() <= 0.05 * height) & (speeds <= 0.5 * height)
        got = np.stack([mine[mine["joint"] == f].sort_values("frame")["contact"].to_numpy()
                        for f in feet], axis=1)
        assert (got == touch).mean() > 0.99       # float32 ties at the thresholds aside
        assert stats.loc[path.name, "contact_fraction"] == pytest.approx(got.mean())


def reference_rest(rig) -> dict[str, np.ndarray]:
    """Rest-pose world positions: sums of offsets down the chain."""
    out, world = {}, {}
    for j, name in enumerate(rig.names):
        p = rig.parents[j]
        world[j] = np.asarray(rig.offsets[j], float) + (world[p] if p >= 0 else 0.0)
        out[name] = world[j]
        if j in rig.ends:
            out[f"{name}_End"] = world[j] + np.asarray(rig.ends[j], float)
    return out


def test_features_npz_holds_the_same_arrays(library, client, tmp_path):
    files = library["good"][:3]
    bones.batch.run("features", [str(p) for p in files], tmp_path / "p", client=client)
    bones.batch.run("features", [str(p) for p in files], tmp_path / "n", client=client,
                    format="npz")
    rigs = {r.name: r for r in RIGS}
    for path in files:
        with np.load(tmp_path / "n" / path.with_suffix(".features.npz").name) as z:
            expected, _ = reference_positions(rigs[path.name.split("_")[0]], path.read_text())
            names = list(z["names"])
            for name, xyz in expected.items():
                np.testing.assert_allclose(z["clip0_positions"][:, names.index(name)], xyz,
                                           atol=1e-6)


# --- info, validate, render ----------------------------------------------------------------

def test_info_table(library, client, tmp_path):
    report = bones.batch.run("info", [library["root"]], client=client)
    rows = by_rel(report)
    joints = {"chain": 5, "biped": 12, "arm": 4}
    for path in library["good"][:30]:
        row = rows[str(path.relative_to(library["root"]))]
        lines = path.read_text().split("MOTION\n", 1)[1].splitlines()
        frames, frame_time = int(lines[0].split(":")[1]), float(lines[1].split(":")[1])
        assert row["joints"] == joints[path.name.split("_")[0]]
        assert row["frames"] == frames
        assert row["fps"] == pytest.approx(1 / frame_time)
        assert row["duration"] == pytest.approx((frames - 1) * frame_time)
    assert report.counts["error"] == BAD


def test_validate_reports_every_bad_file(library, client):
    report = bones.batch.run("validate", [library["root"]], client=client)
    assert {r["file"] for r in report.errors} == {str(p) for p in library["bad"]}
    assert {r["error"] for r in report.errors} == {"FormatError"}


def test_render_png_strips(library, client, tmp_path):
    from PIL import Image

    from bones.render.context import NoContextError, headless_context

    try:
        headless_context()
    except NoContextError as e:
        pytest.skip(str(e))
    files = library["good"][:3]
    report = bones.batch.run("render", [str(p) for p in files], tmp_path, client=client,
                             thumbnail="png", size="64x48", frames=4)
    assert report.counts["ok"] == 3, report.errors
    for path in files:
        with Image.open(tmp_path / path.with_suffix(".png").name) as image:
            assert image.size == (4 * 64, 48)
            pixels = np.asarray(image.convert("RGB"))
        assert pixels.reshape(-1, 3).max(axis=0).sum() > 0       # something was drawn


# --- a job that runs past its time limit ---------------------------------------------------

@dataclass(frozen=True)
class SlowInfo(Job):
    name: ClassVar[str] = "info"
    slow: str = ""

    def run_file(self, item, out_dir):
        if str(item.path) == self.slow:
            end = time.monotonic() + 60
            while time.monotonic() < end:
                time.sleep(0.01)
        return {"joints": 1}


def test_a_file_past_the_time_limit_is_an_error_row(library, client):
    files = library["good"][:4]
    report = bones.batch.run(SlowInfo(slow=str(files[1])), [str(p) for p in files],
                             client=client, time_limit=1.0)
    rows = by_rel(report)
    assert rows[files[1].name]["error"] == "TimeLimitError"
    assert rows[files[1].name]["seconds"] < 10
    assert report.counts["ok"] == 3
