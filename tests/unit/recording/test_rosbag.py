"""ROS bags as IMU recordings: ROS1 ``.bag``, ROS2 sqlite3 and MCAP bags written here by rosbags
itself, read by :func:`imunoise.recording.load` and checked against the same samples written to
a CSV (the independent implementation: the text reader and its exact integer-ns time path)."""

from __future__ import annotations

import re
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from imunoise import pipeline, recording
from imunoise.cli.main import main
from imunoise.errors import LimitExceededError, RecordingError, UnsupportedFormatError
from imunoise.recording import ReadLimits, TopicInfo, list_topics, load
from imunoise.recording import rosbag as rb

#: 2023-11-14 22:13:20 UTC, ns: a Unix-epoch start like a real ROS clock.
T0_NS = 1_700_000_000_000_000_000
IMU = "sensor_msgs/msg/Imu"
HEADER = ("t [ns],gyro_x [rad/s],gyro_y [rad/s],gyro_z [rad/s],accel_x [m/s^2],"
          "accel_y [m/s^2],accel_z [m/s^2]")
KINDS = ("ros1", "sqlite3", "mcap")


def simulate(n: int = 20_000, rate: float = 100.0, seed: int = 20261225
             ) -> tuple[np.ndarray, np.ndarray]:
    """Static 6-axis IMU: bias + white noise + random walk; stamps with ±0.2 ms jitter.

    Returns (stamps int64 ns (n,), data float64 (n, 6) in rad/s and m/s²).
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate
    white = np.array([3e-3, 3e-3, 3e-3, 2e-3, 2e-3, 2e-3]) / np.sqrt(dt)  # N / sqrt(dt)
    walk = np.array([1e-5, 1e-5, 1e-5, 4e-5, 4e-5, 4e-5]) * np.sqrt(dt)  # K * sqrt(dt)
    bias = np.array([1e-3, -2e-3, 5e-4, 0.02, -0.01, 9.80665])
    data = (bias + white * rng.standard_normal((n, 6))
            + np.cumsum(walk * rng.standard_normal((n, 6)), axis=0))
    period = round(1e9 / rate)
    stamps = T0_NS + np.arange(n, dtype=np.int64) * period + rng.integers(-200_000, 200_000, n)
    return stamps.astype(np.int64), data


def write_csv(path: Path, stamps: np.ndarray, data: np.ndarray) -> Path:
    """The same samples as text: integer ns stamps, values with repr (exact round trip)."""
    lines = [HEADER] + [f"{int(t)}," + ",".join(repr(v) for v in row)
                        for t, row in zip(stamps.tolist(), data.tolist(), strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _imu_messages(ts: Any, stamps: np.ndarray, data: np.ndarray, ros1: bool,
                  frame_ids: Sequence[str] | None = None) -> Iterator[bytes]:
    """Serialized ``sensor_msgs/msg/Imu`` messages (rosbags' typesys)."""
    types = ts.types
    imu, header, time = (types["sensor_msgs/msg/Imu"], types["std_msgs/msg/Header"],
                         types["builtin_interfaces/msg/Time"])
    quat, vec = types["geometry_msgs/msg/Quaternion"], types["geometry_msgs/msg/Vector3"]
    cov = np.full(9, -1.0)  # "no estimate" covariances: must be ignored
    for i, (t, row) in enumerate(zip(stamps.tolist(), data.tolist(), strict=True)):
        kw = {"stamp": time(sec=t // 10**9, nanosec=t % 10**9),
              "frame_id": frame_ids[i] if frame_ids is not None else "imu_link"}
        if ros1:
            kw["seq"] = i
        msg = imu(header=header(**kw), orientation=quat(x=0.0, y=0.0, z=0.0, w=1.0),
                  orientation_covariance=cov, angular_velocity=vec(x=row[0], y=row[1], z=row[2]),
                  angular_velocity_covariance=cov,
                  linear_acceleration=vec(x=row[3], y=row[4], z=row[5]),
                  linear_acceleration_covariance=cov)
        if ros1:
            yield bytes(ts.serialize_ros1(msg, IMU))
        else:
            yield bytes(ts.serialize_cdr(msg, IMU))


def write_bag(path: Path, kind: str, imu: dict[str, tuple[np.ndarray, np.ndarray]],
              strings: dict[str, int] | None = None, *, zero_header: bool = False,
              frame_ids: Sequence[str] | None = None, compress: bool = False) -> Path:
    """A bag with Imu topics ``imu`` ({topic: (stamps, data)}) and ``std_msgs/msg/String``
    topics ``strings`` ({topic: count}). Receive time = stamp + 1 ms (the header is what is
    read; it stays in order when the stamps do not); with ``zero_header`` the header stamps
    are 0 and the receive time is the stamp.
    ``kind``: "ros1" (a .bag file) or "sqlite3" / "mcap" (a ROS2 bag directory);
    ``compress``: bz2 chunks (ROS1), zstd chunks (MCAP)."""
    from rosbags.typesys import Stores, get_typestore

    ros1 = kind == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    if ros1:
        from rosbags.rosbag1 import Writer as Ros1Writer

        writer: Any = Ros1Writer(path)
        if compress:
            writer.set_compression(Ros1Writer.CompressionFormat.BZ2)
    else:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin
        from rosbags.rosbag2 import Writer as Ros2Writer

        plugin = StoragePlugin.SQLITE3 if kind == "sqlite3" else StoragePlugin.MCAP
        writer = Ros2Writer(path, version=9, storage_plugin=plugin)
        if compress:
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    with writer as w:
        for topic, (stamps, data) in imu.items():
            conn = w.add_connection(topic, IMU, typestore=ts)
            header = np.zeros_like(stamps) if zero_header else stamps
            receive = np.sort(stamps) + (0 if zero_header else 1_000_000)
            for t, raw in zip(receive.tolist(),
                              _imu_messages(ts, header, data, ros1, frame_ids), strict=True):
                w.write(conn, t, raw)
        string = ts.types["std_msgs/msg/String"]
        for topic, count in (strings or {}).items():
            conn = w.add_connection(topic, "std_msgs/msg/String", typestore=ts)
            for i in range(count):
                msg = (ts.serialize_ros1 if ros1 else ts.serialize_cdr)(
                    string(data=f"status {i}"), "std_msgs/msg/String")
                w.write(conn, T0_NS + i * 10**9, bytes(msg))
    return path


def storage_file(bag_dir: Path) -> Path:
    """The one storage file (.db3 / .mcap) of a ROS2 bag directory."""
    (found,) = [p for p in bag_dir.iterdir() if p.suffix in (".db3", ".mcap")]
    return found


def quiet_load(path: Path, **kw: object) -> recording.Recording:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", recording.RecordingWarning)
        return load(path, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def same_data(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same 20 000 samples at 100 Hz as a CSV, a ROS1 bag and a ROS2 bag (MCAP storage,
    the faster writer; sqlite3 storage: the small bags below, to keep the file under 20 s)."""
    base = tmp_path_factory.mktemp("same")
    stamps, data = simulate()
    out = {"csv": write_csv(base / "static.csv", stamps, data)}
    for kind in ("ros1", "mcap"):
        name = "static.bag" if kind == "ros1" else f"static_{kind}"
        out[kind] = write_bag(base / name, kind, {"/imu/data": (stamps, data)},
                              {"/status": 3})
    return out


def test_csv_and_bags_give_the_same_recording_and_analysis(same_data: dict[str, Path]) -> None:
    ref = quiet_load(same_data["csv"])
    assert ref.rate_hz == pytest.approx(100.0, rel=1e-3)
    # the five-term fit; max_gm=0 skips the slow Gauss-Markov filter-model search (the same
    # code for every source)
    ref_an = pipeline.analyze(ref, max_gm=0)
    for kind in ("ros1", "mcap"):
        rec = quiet_load(same_data[kind])
        assert rec.names == rb.CHANNELS and rec.units == ("rad/s",) * 3 + ("m/s^2",) * 3
        assert rec.kinds == ("gyro",) * 3 + ("accel",) * 3
        # same samples and times, bit for bit (header.stamp, not the receive time +1 ms)
        np.testing.assert_array_equal(rec.data, ref.data)
        assert rec.time is not None and ref.time is not None
        np.testing.assert_array_equal(rec.time, ref.time)
        assert rec.rate_hz == ref.rate_hz and rec.segments == ref.segments
        an = pipeline.analyze(rec, max_gm=0)
        np.testing.assert_array_equal(an.allan["oadev"].taus, ref_an.allan["oadev"].taus)
        np.testing.assert_allclose(an.allan["oadev"].deviation, ref_an.allan["oadev"].deviation,
                                   rtol=1e-12, atol=0)
        for got, exp in zip(an.channels, ref_an.channels, strict=True):
            for term in ("N", "B", "K", "Q", "R"):
                assert getattr(got.five_term, term) == pytest.approx(
                    getattr(exp.five_term, term), rel=1e-12, abs=0), (kind, got.name, term)


def test_storage_files_load_alone(tmp_path: Path) -> None:
    """A ROS2 bag directory, its .db3 or .mcap file alone, even renamed: the CSV's samples."""
    stamps, data = simulate(400, seed=3)
    ref = quiet_load(write_csv(tmp_path / "ref.csv", stamps, data))
    assert rb.detect(tmp_path / "ref.csv") is None
    for kind in KINDS:
        bag = write_bag(tmp_path / (f"{kind}.bag" if kind == "ros1" else kind), kind,
                        {"/imu/data": (stamps, data)}, {"/status": 3})
        assert list_topics(bag) == (
            TopicInfo("/imu/data", IMU, 400), TopicInfo("/status", "std_msgs/msg/String", 3))
        single = bag if kind == "ros1" else storage_file(bag)
        assert rb.detect(single) == ("rosbag1" if kind == "ros1" else kind)
        assert rb.detect(bag) == ("rosbag1" if kind == "ros1" else "rosbag2")
        renamed = tmp_path / f"renamed_{kind}.bin"
        renamed.write_bytes(single.read_bytes())
        for path in {bag, single, renamed}:
            rec = quiet_load(path)
            np.testing.assert_array_equal(rec.data, ref.data)
            assert rec.time is not None and ref.time is not None
            np.testing.assert_array_equal(rec.time, ref.time)
            assert rec.rate_hz == ref.rate_hz


@pytest.fixture(scope="module")
def two_imus(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[Path, np.ndarray]]:
    base = tmp_path_factory.mktemp("two")
    s1, d1 = simulate(300, seed=1)
    s2, d2 = simulate(200, rate=200.0, seed=2)
    out = {}
    for kind in KINDS:
        bag = write_bag(base / (f"two_{kind}" + (".bag" if kind == "ros1" else "")), kind,
                        {"/imu/a": (s1, d1), "/imu/b": (s2, d2)}, {"/status": 2})
        out[kind] = (bag, d2)
    return out


@pytest.mark.parametrize("kind", KINDS)
def test_several_imu_topics_need_a_topic(kind: str,
                                         two_imus: dict[str, tuple[Path, np.ndarray]]) -> None:
    bag, d2 = two_imus[kind]
    with pytest.raises(RecordingError, match=re.escape(
            f"{bag.name}: 2 {IMU} topics: '/imu/a' ({IMU}, 300 messages), '/imu/b' ({IMU}, "
            "200 messages); pick one with topic= (CLI --topic)")):
        load(bag)
    rec = quiet_load(bag, topic="/imu/b")
    np.testing.assert_array_equal(rec.data, d2)
    assert rec.rate_hz == pytest.approx(200.0, rel=1e-3)
    with pytest.raises(RecordingError, match=r"no topic '/imu/c'; its sensor_msgs/msg/Imu "
                                             r"topics: '/imu/a' .*300 messages.*'/imu/b'"):
        load(bag, topic="/imu/c")
    with pytest.raises(RecordingError, match=r"topic '/status' holds std_msgs/msg/String "
                                             r"messages, expected sensor_msgs/msg/Imu"):
        load(bag, topic="/status")


def test_columns_select_among_the_six(two_imus: dict[str, tuple[Path, np.ndarray]]) -> None:
    bag, d2 = two_imus["ros1"]
    rec = quiet_load(bag, topic="/imu/b", columns=["accel_z", 0])
    assert rec.names == ("accel_z", "gyro_x") and rec.kinds == ("accel", "gyro")
    np.testing.assert_array_equal(rec.data, d2[:, [5, 0]])
    with pytest.raises(RecordingError, match="unknown column 'temp'; available columns: "
                                             "'gyro_x'"):
        load(bag, topic="/imu/b", columns=["temp"])


@pytest.mark.parametrize("kind", KINDS)
def test_no_imu_topic_lists_the_topics(kind: str, tmp_path: Path) -> None:
    bag = write_bag(tmp_path / ("none.bag" if kind == "ros1" else "none"), kind, {},
                    {"/status": 2, "/log": 1})
    with pytest.raises(RecordingError, match=re.escape(
            f"{bag.name}: no {IMU} topic; the bag's topics: '/log' (std_msgs/msg/String, 1 "
            "messages), '/status' (std_msgs/msg/String, 2 messages)")):
        load(bag)


@pytest.mark.parametrize("kind", KINDS)
def test_truncated_bag_is_an_error_naming_the_file(kind: str, tmp_path: Path) -> None:
    stamps, data = simulate(500)
    bag = write_bag(tmp_path / ("t.bag" if kind == "ros1" else "t"), kind,
                    {"/imu": (stamps, data)})
    target = bag if kind == "ros1" else storage_file(bag)
    raw = target.read_bytes()
    for keep in (len(raw) // 2, len(raw) - 7, 20):
        cut = tmp_path / f"cut{keep}{target.suffix}"
        cut.write_bytes(raw[:keep])
        with pytest.raises(RecordingError, match=rf"^{re.escape(cut.name)}: not a readable "
                                                 r".*bag.*\(truncated or damaged\?\)"):
            load(cut)
    empty = tmp_path / f"empty{target.suffix}"
    empty.write_bytes(b"")
    with pytest.raises(UnsupportedFormatError, match=f"{empty.name} is not a ROS bag"):
        load(empty)


def _stamps_error(tmp_path: Path, kind: str, stamps: np.ndarray,
                  data: np.ndarray, **kw: object) -> tuple[str, str]:
    """The bag's and the CSV's error messages for the same stamps."""
    bag = write_bag(tmp_path / ("s.bag" if kind == "ros1" else f"s_{kind}"), kind,
                    {"/imu": (stamps, data)})
    csv = write_csv(tmp_path / "s.csv", stamps, data)
    with pytest.raises(RecordingError) as from_bag:
        load(bag, **kw)  # type: ignore[arg-type]
    with pytest.raises(RecordingError) as from_csv:
        load(csv, **kw)  # type: ignore[arg-type]
    return str(from_bag.value), str(from_csv.value)


@pytest.mark.parametrize("kind", ["ros1", "sqlite3"])
def test_duplicate_and_backward_stamps(kind: str, tmp_path: Path) -> None:
    stamps, data = simulate(100)
    stamps[50] = stamps[49]  # a duplicate
    stamps[70], stamps[71] = stamps[71], stamps[70]  # one backwards
    got, csv = _stamps_error(tmp_path, kind, stamps, data)
    assert got.startswith(f"{'s.bag' if kind == 'ros1' else 's_' + kind} message 50 of topic "
                          "'/imu': timestamp ")
    assert "is not after the previous one (message 49 of topic '/imu'" in got
    assert got.endswith("2 interval(s) of 'header.stamp' are not increasing (1 duplicate, "
                        "1 backwards)")
    # the loader's own message for the same stamps in a CSV (line 52 = row 50 after the header)
    assert csv.split(": timestamp ")[1].split(" s (from")[0] == \
        got.split(": timestamp ")[1].split(" s (from")[0]
    assert csv.endswith("2 interval(s) of 't' are not increasing (1 duplicate, 1 backwards)")


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_gap_is_reported_and_split_like_a_csv(kind: str, tmp_path: Path) -> None:
    stamps, data = simulate(300)
    keep = np.r_[0:120, 125:300]  # 5 dropped samples
    stamps, data = stamps[keep], data[keep]
    got, csv = _stamps_error(tmp_path, kind, stamps, data)
    assert "1 gap(s) (intervals > 1.5 x the median" in got
    assert "before message 120 of topic '/imu'" in got and "gaps='split'" in got
    assert got.split("median")[1].split("before")[0] == csv.split("median")[1].split("before")[0]
    bag = tmp_path / ("s.bag" if kind == "ros1" else f"s_{kind}")
    split, ref = quiet_load(bag, gaps="split"), quiet_load(tmp_path / "s.csv", gaps="split")
    assert split.segments == ref.segments == ((0, 120), (120, 295))
    filled = quiet_load(bag, gaps="fill")
    np.testing.assert_array_equal(filled.data, quiet_load(tmp_path / "s.csv", gaps="fill").data)


@pytest.mark.parametrize("kind", ["ros1", "sqlite3"])  # MCAP: the next test
def test_rows_over_max_rows(kind: str, tmp_path: Path) -> None:
    stamps, data = simulate(200)
    bag = write_bag(tmp_path / ("r.bag" if kind == "ros1" else "r"), kind,
                    {"/imu": (stamps, data)})
    with pytest.raises(LimitExceededError, match=r"topic '/imu' declares 200 messages, more "
                                                 r"than 150 rows \(limit max_rows=150\)"):
        load(bag, limits=ReadLimits(max_rows=150))
    assert quiet_load(bag, limits=ReadLimits(max_rows=200)).n_samples == 200
    with pytest.raises(LimitExceededError, match=r"bag data, more than 1 KiB \(limit "
                                                 r"max_bytes=1024\)"):
        load(bag, limits=ReadLimits(max_bytes=1024))


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_compressed_chunks_read_and_their_declared_size_is_a_budget(kind: str,
                                                                    tmp_path: Path) -> None:
    stamps, data = simulate(600)
    data[:, :] = np.round(data, 2)  # compresses well: the file is far smaller than its data
    bag = write_bag(tmp_path / ("c.bag" if kind == "ros1" else "c"), kind,
                    {"/imu": (stamps, data)}, compress=True)
    ref = quiet_load(write_csv(tmp_path / "c.csv", stamps, data))
    np.testing.assert_array_equal(quiet_load(bag).data, ref.data)
    size = rb._size(bag)
    assert size < 600 * 300 // 2, size
    with pytest.raises(LimitExceededError, match=r"its chunks declare .* of uncompressed data, "
                                                 rf"more than .* \(limit max_bytes={2 * size}\)"):
        load(bag, limits=ReadLimits(max_bytes=2 * size))


def test_rows_are_counted_while_reading(tmp_path: Path) -> None:
    """A metadata.yaml that understates the count: the rows are refused as they are read."""
    stamps, data = simulate(200)
    bag = write_bag(tmp_path / "lie", "mcap", {"/imu": (stamps, data)})
    meta = bag / "metadata.yaml"
    meta.write_text(meta.read_text().replace("message_count: 200", "message_count: 10"))
    assert list_topics(bag) == (TopicInfo("/imu", IMU, 10),)
    with pytest.raises(LimitExceededError, match=r"lie message 150: topic '/imu' has more than "
                                                 r"150 messages \(rows\) \(limit max_rows=150\)"):
        load(bag, limits=ReadLimits(max_rows=150))


def test_zero_header_stamps_fall_back_to_receive_time(tmp_path: Path) -> None:
    stamps, data = simulate(200)
    bag = write_bag(tmp_path / "z.bag", "ros1", {"/imu": (stamps, data)}, zero_header=True)
    with pytest.warns(recording.RecordingWarning, match="every header.stamp of topic '/imu' "
                                                        "is zero; using the bag's receive time"):
        rec = load(bag)
    ref = quiet_load(write_csv(tmp_path / "z.csv", stamps, data))
    assert rec.time is not None and ref.time is not None
    np.testing.assert_array_equal(rec.time, ref.time)


def test_frame_id_lengths_vary_message_by_message(tmp_path: Path) -> None:
    """Messages of different lengths take the rosbags deserializer: the same samples."""
    stamps, data = simulate(300)
    ids = [f"imu{'_' * (i % 7)}" for i in range(300)]
    ref = quiet_load(write_csv(tmp_path / "f.csv", stamps, data))
    for kind in ("ros1", "sqlite3"):
        bag = write_bag(tmp_path / f"f_{kind}", kind, {"/imu": (stamps, data)}, frame_ids=ids)
        np.testing.assert_array_equal(quiet_load(bag).data, ref.data)


@pytest.mark.parametrize("fmt", ["ros1", "cdr-le", "cdr-be"])
def test_the_numpy_fast_path_is_taken_and_exact(fmt: str) -> None:
    """The vectorized decoding of the standard layout (which the reader checks against the
    rosbags deserializer, falling back to it) gives the stamps and samples written."""
    from rosbags.typesys import Stores, get_typestore

    stamps, data = simulate(50)
    ros1 = fmt == "ros1"
    ts = get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.ROS2_HUMBLE)
    raws = list(_imu_messages(ts, stamps, data, ros1))
    if fmt == "cdr-be":
        msgs = [ts.deserialize_cdr(r, IMU) for r in raws]
        raws = [bytes(ts.serialize_cdr(m, IMU, little_endian=False)) for m in msgs]
        assert raws[0][:2] == b"\x00\x00"  # big-endian encapsulation
    fast = rb._standard_layout(raws, ros1)
    assert fast is not None
    np.testing.assert_array_equal(fast[0], stamps)
    np.testing.assert_array_equal(fast[1], data)
    assert rb._standard_layout([raws[0], raws[1][:-8]], ros1) is None  # not one layout


def test_a_modified_ros1_imu_definition_is_refused(tmp_path: Path) -> None:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    msgdef, md5 = ts.generate_msgdef(IMU)
    stamps, data = simulate(20)
    path = tmp_path / "mod.bag"
    with Writer(path) as w:
        conn = w.add_connection("/imu", IMU, msgdef=msgdef + "\nfloat64 extra", md5sum="0" * 32)
        for t, raw in zip(stamps.tolist(), _imu_messages(ts, stamps, data, True), strict=True):
            w.write(conn, t, raw)
    with pytest.raises(RecordingError, match=f"mod.bag: topic '/imu': its {IMU} definition has "
                                             f"md5 {'0' * 32}, not the standard {md5}"):
        load(path)


def test_not_a_bag_and_options_that_do_not_apply(tmp_path: Path) -> None:
    stamps, data = simulate(100)
    csv = write_csv(tmp_path / "static.csv", stamps, data)
    bag = write_bag(tmp_path / "static.bag", "ros1", {"/imu/data": (stamps, data)})
    fake = tmp_path / "fake.bag"
    fake.write_bytes(csv.read_bytes())
    with pytest.raises(UnsupportedFormatError, match=r"fake.bag is not a ROS bag: it does not "
                                                     r"start like a ROS1 bag"):
        load(fake)
    import gzip

    gz = tmp_path / "static.bag.gz"
    gz.write_bytes(gzip.compress(bag.read_bytes()[:4096]))
    with pytest.raises(UnsupportedFormatError, match="is a gzip-compressed ROS bag"):
        load(gz)
    with pytest.raises(RecordingError, match=r"static.bag: time_unit, gyro_unit do\(es\) not "
                                             r"apply to a ROS bag"):
        load(bag, gyro_unit="deg/s", time_unit="ns")
    with pytest.raises(RecordingError, match=r"static.csv: topic='/imu/data' applies only to "
                                             r"ROS bags"):
        load(csv, topic="/imu/data")


def test_cli_topic_option(two_imus: dict[str, tuple[Path, np.ndarray]], tmp_path: Path,
                          capsys: pytest.CaptureFixture[str]) -> None:
    """--topic is a shared loader option (``imunoise analyze`` with it, compared with the CSV:
    tests/integration/test_rosbag_service.py, too slow for a unit test)."""
    bag, _ = two_imus["ros1"]
    assert main(["analyze", str(bag)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("imunoise: error: ") and "'/imu/a' (sensor_msgs/msg/Imu, 300 " \
        "messages)" in err and "--topic" in err and "Traceback" not in err
    assert main(["allan", str(bag), "--topic", "/imu/b", "--json", str(tmp_path / "a.json")]) == 0
    out = capsys.readouterr().out
    assert "gyro_x" in out and "accel_z" in out
