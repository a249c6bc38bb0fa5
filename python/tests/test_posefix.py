"""Tests of the Python package: run() against the command line's summary, read()'s tables
against the summary and the ground truth, the errors, and the GIL released while Rust works.

The comparison with the command line needs the posefix binary: $POSEFIX_BIN, else
$CARGO_TARGET_DIR/debug/posefix or target/debug/posefix in the repo; without one that test is
skipped, unless POSEFIX_REQUIRE_BIN=1 (CI), which fails it.
"""

import json
import os
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import posefix

REPO = Path(__file__).resolve().parents[2]
SAMPLE = REPO / "testdata" / "sample.mcap"
# sample.mcap: `posefix simulate --scans 300 --seed 7`, its map attached, ground truth on
# /ground_truth
SAMPLE_SCANS = 300


def binary():
    candidates = [os.environ.get("POSEFIX_BIN")]
    if os.environ.get("CARGO_TARGET_DIR"):
        candidates.append(str(Path(os.environ["CARGO_TARGET_DIR"]) / "debug" / "posefix"))
    candidates.append(str(REPO / "target" / "debug" / "posefix"))
    for c in candidates:
        if c and Path(c).is_file():
            return c
    if os.environ.get("POSEFIX_REQUIRE_BIN") == "1":
        pytest.fail(f"no posefix binary among {candidates}: build it with `cargo build` or set POSEFIX_BIN")
    pytest.skip("no posefix binary: `cargo build` or set POSEFIX_BIN")


@pytest.fixture(scope="module")
def sample_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "sample.corrected.mcap"
    summary = posefix.run(SAMPLE, out)
    return summary, out


def test_summary_is_the_command_lines(sample_run, tmp_path):
    summary, out = sample_run
    cli_out = tmp_path / "cli.mcap"
    done = subprocess.run(
        [binary(), "run", str(SAMPLE), "-o", str(cli_out), "--summary", "-", "--quiet"],
        check=True,
        capture_output=True,
        text=True,
    )
    cli = json.loads(done.stdout)
    assert set(summary) == set(cli)
    for key in cli:
        if key in ("output", "elapsed_s"):
            continue
        assert summary[key] == cli[key], key
    assert summary["output"] == str(out)
    # the same bytes as the command line's output
    assert out.read_bytes() == cli_out.read_bytes()


def test_summary_counts_the_scans(sample_run):
    summary, _ = sample_run
    assert summary["scans"] == SAMPLE_SCANS
    assert sum(summary["statuses"].values()) == summary["scans"]
    assert summary["scans_corrected"] + summary["scans_uncorrected"] == summary["scans"]
    assert summary["error_corrected"]["rms"] < summary["error_odometry"]["rms"]


def test_read_tables_match_the_summary(sample_run):
    summary, out = sample_run
    o = posefix.read(out)
    poses, pairs = o.poses, o.pairs
    assert len(poses) == summary["scans"]
    assert list(poses.columns[:5]) == ["stamp_ns", "time", "x", "y", "yaw"]
    assert poses["stamp_ns"].is_monotonic_increasing
    # the statuses, scan by scan, add up to the summary's
    counts = poses["status_name"].value_counts().to_dict()
    for name, n in summary["statuses"].items():
        assert counts.get(name.replace("_", " "), 0) == n, name
    assert set(poses["status"]) <= set(posefix.STATUS_NAMES)
    # the pairs histogram is the count of scans with each number of pairs
    hist = np.bincount(poses["pairs"], minlength=len(summary["pairs_histogram"]))
    assert list(hist) == summary["pairs_histogram"]
    # one row of pairs per pair of /posefix/alignment, each near its landmark
    assert len(pairs) == poses["pairs"].sum() > 0
    assert (pairs.groupby("scan").size() == poses["pairs"][pairs["scan"].unique()].values).all()
    assert pairs["distance"].max() < float(posefix.parameters()["max_pair_distance"]["default"])
    lm = o.landmarks
    assert len(lm) > 0
    row = pairs.iloc[0]
    assert lm["x"][row["landmark"]] == row["landmark_x"]
    assert lm["id"][row["landmark"]] == row["landmark_id"]


def alignment_landmarks(path):
    """Per aligned scan's stamp, /posefix/alignment's `landmarks`, decoded by the Python mcap
    ROS 2 reader from the definition in the file (independently of posefix)."""
    pytest.importorskip("mcap_ros2", reason="pip install mcap-ros2-support")
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, _, _, m in reader.iter_decoded_messages(topics=["/posefix/alignment"]):
            stamp = m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
            assert len(m.landmarks) == m.detections
            out[stamp] = list(m.landmarks)
    return out


@pytest.mark.parametrize("method", ["robust", "lecture"])
def test_pairs_are_the_alignments_landmarks(method, tmp_path):
    out = tmp_path / f"{method}.mcap"
    posefix.run(SAMPLE, out, method=method)
    o = posefix.read(out)
    pairs, poses, lm = o.pairs, o.poses, o.landmarks
    recorded = alignment_landmarks(out)
    assert len(recorded) == len(poses)
    # one row per detection the alignment gives a landmark, that landmark
    expected = sorted(
        (stamp, k, l) for stamp, ls in recorded.items() for k, l in enumerate(ls) if l >= 0
    )
    rows = sorted(zip(pairs["stamp_ns"], pairs["detection"], pairs["landmark"]))
    assert rows == expected
    assert len(rows) == poses["pairs"].sum() > 0
    # the landmark's row of the map, and the detection (placed by the corrected pose) near it
    assert (pairs["landmark_id"].values == lm["id"].values[pairs["landmark"].values]).all()
    assert (pairs["landmark_x"].values == lm["x"].values[pairs["landmark"].values]).all()
    gate = float(posefix.parameters()["max_pair_distance"]["default"])
    assert pairs["distance"].max() < gate
    d = np.hypot(pairs["detection_x"] - pairs["landmark_x"], pairs["detection_y"] - pairs["landmark_y"])
    assert np.allclose(d, pairs["distance"])


def test_corrected_poses_are_close_to_the_truth(sample_run):
    summary, out = sample_run
    p = posefix.read(out).poses
    assert p[["truth_x", "truth_y"]].notna().all().all()
    err = np.hypot(p["x"] - p["truth_x"], p["y"] - p["truth_y"])
    odom = np.hypot(p["odom_x"] - p["truth_x"], p["odom_y"] - p["truth_y"])
    assert err.max() < 0.05
    assert odom.max() > 10 * err.max(), "the odometry drifts, the corrected poses do not"
    # the summary's figures, from the same poses and truth
    assert np.sqrt((err**2).mean()) == pytest.approx(summary["error_corrected"]["rms"], rel=1e-6)
    assert np.sqrt((odom**2).mean()) == pytest.approx(summary["error_odometry"]["rms"], rel=1e-6)
    truth = posefix.read(out).truth
    assert len(truth) == SAMPLE_SCANS, "the sample logs the truth at every scan"
    assert (truth["x"].values == p["truth_x"].values).all()


def test_read_without_pandas_gives_numpy_arrays(sample_run):
    _, out = sample_run
    o = posefix.read(out, pandas=False)
    assert isinstance(o.poses, dict)
    assert all(isinstance(v, np.ndarray) for v in o.poses.values())
    assert {len(v) for v in o.poses.values()} == {SAMPLE_SCANS}
    assert o.poses["stamp_ns"].dtype == np.int64
    assert o.pairs["detection_x"].dtype == np.float64
    assert len({len(v) for v in o.pairs.values()}) == 1


def test_parameters_change_the_run(tmp_path):
    lecture = posefix.run(SAMPLE, tmp_path / "a.mcap", method="lecture", max_pair_distance=0.3)
    assert not {"tracking", "cylinder_offsets", "odometry_scale"} & lecture.keys(), "the robust method's"
    robust = posefix.run(SAMPLE, tmp_path / "r.mcap", method="robust")
    assert robust["tracking"]["lost_episodes_total"] == 0
    # numbers of another Python type, paths, numpy values
    again = posefix.run(SAMPLE, tmp_path / "b.mcap", method="lecture", max_pair_distance=np.float32(0.3), threads=np.int64(1))
    assert again["pairs_histogram"] == lecture["pairs_histogram"]


def test_landmarks_from_a_file(sample_run, tmp_path):
    summary, out = sample_run
    lm = posefix.read(out).landmarks
    csv = tmp_path / "map.csv"
    csv.write_text("x,y,id,diameter\n" + "".join(f"{r.x!r},{r.y!r},{r.id},{r.diameter!r}\n" for r in lm.itertuples()))
    with_file = posefix.run(SAMPLE, tmp_path / "c.mcap", landmarks=csv)
    assert with_file["pairs_histogram"] == summary["pairs_histogram"]
    # a map with one landmark moved far away: its pairs are gone
    moved = lm.copy()
    moved.loc[0, "x"] += 100.0
    csv.write_text("x,y,id,diameter\n" + "".join(f"{r.x!r},{r.y!r},{r.id},{r.diameter!r}\n" for r in moved.itertuples()))
    o = posefix.read(posefix.run(SAMPLE, tmp_path / "d.mcap", landmarks=str(csv))["output"])
    assert 0 not in set(o.pairs["landmark"])


def test_read_gives_the_map_the_run_used(sample_run, tmp_path):
    # the sample's map in reverse order, given as a file: the output keeps the input's
    # attachment, and its pairs are indices into the map the run used, as is the table
    summary, out = sample_run
    lm = posefix.read(out).landmarks
    rev = lm.iloc[::-1].reset_index(drop=True)
    csv = tmp_path / "reversed.csv"
    csv.write_text("x,y,id,diameter\n" + "".join(f"{r.x!r},{r.y!r},{r.id},{r.diameter!r}\n" for r in rev.itertuples()))
    o = posefix.read(posefix.run(SAMPLE, tmp_path / "r.mcap", landmarks=csv)["output"])
    assert (o.landmarks["id"].values == rev["id"].values).all()
    assert (o.landmarks["x"].values == rev["x"].values).all()
    assert (o.landmarks["diameter"].values == rev["diameter"].values).all()
    assert len(o.pairs) > 0
    assert o.pairs["distance"].max() < float(posefix.parameters()["max_pair_distance"]["default"])


def test_unknown_parameter_names_it():
    with pytest.raises(TypeError, match="depth_jupm") as e:
        posefix.run(SAMPLE, "never.mcap", depth_jupm=0.2)
    assert "depth_jump" in str(e.value), "lists the parameters"
    assert not Path("never.mcap").exists()


def test_bad_values_name_the_parameter():
    with pytest.raises(ValueError, match="depth_jump"):
        posefix.run(SAMPLE, "never.mcap", depth_jump="far")
    with pytest.raises(ValueError, match="max_pair_distance must be a positive number"):
        posefix.run(SAMPLE, "never.mcap", max_pair_distance=-1.0)
    with pytest.raises(ValueError, match="method.*robust, lecture|method"):
        posefix.run(SAMPLE, "never.mcap", method="best")
    with pytest.raises(ValueError, match="initial_pose"):
        posefix.run(SAMPLE, "never.mcap", initial_pose={"x": 1})


def test_missing_files_are_named(tmp_path):
    missing = tmp_path / "no-such-log.mcap"
    with pytest.raises(posefix.PosefixError, match="no-such-log.mcap"):
        posefix.run(missing, tmp_path / "out.mcap")
    with pytest.raises(posefix.PosefixError, match="no-such-map.csv"):
        posefix.run(SAMPLE, tmp_path / "out.mcap", landmarks=tmp_path / "no-such-map.csv")
    with pytest.raises(posefix.PosefixError, match="no-such-log.mcap"):
        posefix.read(missing)
    # an input that is no posefix output: read says which channel it lacks
    with pytest.raises(posefix.PosefixError, match="/posefix/pose"):
        posefix.read(SAMPLE)
    assert issubclass(posefix.PosefixError, Exception)


def test_run_releases_the_gil(tmp_path):
    """A Python thread keeps counting while run() works in another: with the GIL held for the
    whole run, the counter would stop for as long as the run takes."""
    runs = 3
    done = []

    def work():
        for i in range(runs):
            posefix.run(SAMPLE, tmp_path / f"gil{i}.mcap", threads=1)
        done.append(time.perf_counter())

    ticks = []
    worker = threading.Thread(target=work)
    start = time.perf_counter()
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0.001)
    worker.join()
    elapsed = done[0] - start
    gaps = np.diff([start] + ticks + [done[0]])
    assert elapsed > 0.05, "the runs are long enough to tell"
    # the longest the counting thread went without running, against a run's length
    assert gaps.max() < elapsed / runs / 2, (gaps.max(), elapsed)
    assert len(ticks) > 20
