"""Round trips, crash safety, resume and repair of rollover.bags (rosbag2-layout MCAP)."""

from __future__ import annotations

import inspect
import math
import os
import shutil
import signal
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SRC = Path(__file__).resolve().parents[1] / "src"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

from rollover import bags  # noqa: E402

AnyReader = pytest.importorskip("rosbags.highlevel").AnyReader

TRICKY = [0.0, -0.0, 1.0 / 3.0, math.pi, 5e-324, 1.7976931348623157e308, math.inf, -math.inf]


def bits(x: float) -> bytes:
    return struct.pack("<d", x)


def gait(i: int, **extra: Any) -> dict[str, Any]:
    """A flat gait record with awkward numbers."""
    record = {
        "ra": 0.01 * (i + 1),
        "rb": 0.4 - 0.01 * i,
        "slope": -0.034906585 - 1e-3 * i,
        "found": i % 3 != 2,
        "stable": i % 2 == 0,
        "status": 0 if i % 3 != 2 else 1,
        "message": "" if i % 3 != 2 else f"no convergence after {i} iterations ✓",
        "velocity": 0.4 + i / 7.0,
        "step_length": 0.5 + i / 11.0,
        "step_period": 1.0 / (i + 3),
        "cot": 0.05 / (i + 1),
        "peak_grf": 1234.5678 + i,
        "peak_grf_normalized": 1.5 + 1e-15 * i,
        "required_friction": 0.2 + math.ulp(0.2) * i,
        "max_abs_eigenvalue": 0.9 - i / 13.0,
        "iterations": 7 + i,
        "residual": 1e-12 * (i + 1),
        "fixed_point": [TRICKY[(i + k) % len(TRICKY)] for k in range(8)],
        "eigenvalues": [complex(0.1 * k, (-1) ** k * 0.01 * i) for k in range(8)],
        "hip_mass": 80.0,
        "stiffness": 23309.0,
    }
    record.update(extra)
    return record


def assert_same_gait(got: dict[str, Any], want: dict[str, Any]) -> None:
    for key, value in want.items():
        if isinstance(value, float):
            assert bits(got[key]) == bits(value), key
        elif key == "fixed_point":
            assert [bits(v) for v in got[key]] == [bits(v) for v in value]
        elif key == "eigenvalues":
            assert [(bits(c.real), bits(c.imag)) for c in got[key]] == [
                (bits(c.real), bits(c.imag)) for c in value
            ]
        else:
            assert got[key] == value, key


def write_gaits(path: Path, n: int, start: int = 0, **kwargs: Any) -> list[dict[str, Any]]:
    records = [gait(i) for i in range(start, start + n)]
    with bags.BagWriter(path, **kwargs) as writer:
        for i, record in enumerate(records):
            writer.write_gait(record, stamp_ns=1_700_000_000_000_000_000 + (start + i) * 1000)
    return records


def rosbags_messages(path: Path) -> list[tuple[str, int, Any]]:
    with AnyReader([path]) as reader:
        return [(c.topic, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]


# --------------------------------------------------------------------------------------
# Schemas
# --------------------------------------------------------------------------------------


def test_schema_text_uses_package_slash_type_headers() -> None:
    text = bags.schema_text(bags.GAIT_TYPE)
    headers = [line for line in text.splitlines() if line.startswith("MSG:")]
    assert headers == [
        "MSG: std_msgs/Header",
        "MSG: builtin_interfaces/Time",
        "MSG: rollover_interfaces/FootShape",
        "MSG: rollover_interfaces/BipedParams",
    ]
    assert "/msg/" not in "\n".join(headers)
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if line.startswith("MSG:"):
            assert lines[i - 1] == "=" * 80
    assert "uint8 STATUS_OK=0" in text  # constants survive
    root = (bags.REPO_ROOT / "msgs" / "msg" / "GaitResult.msg").read_text()
    assert text.startswith(root)


def test_schema_embedded_in_mcap(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    write_gaits(tmp_path / "bag", 1)
    with open(tmp_path / "bag" / "bag_0.mcap", "rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
    assert summary is not None
    (schema,) = [s for s in summary.schemas.values() if s.name == bags.GAIT_TYPE]
    assert schema.encoding == "ros2msg"
    assert schema.data.decode() == bags.schema_text(bags.GAIT_TYPE)
    for channel in summary.channels.values():
        assert channel.message_encoding == "cdr"
        qos = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        assert qos[0]["reliability"] == "reliable"


def test_vendored_standard_msgs_match_installed_wheels() -> None:
    for type_name, text in bags._VENDORED_MSGS.items():
        pkg, _, name = type_name.split("/")
        installed = Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.msg"
        if not installed.is_file():
            pytest.skip("ROS message wheels not installed")
        assert installed.read_text() == text, type_name


def test_schemas_without_ros_wheels(monkeypatch: pytest.MonkeyPatch) -> None:
    wanted = ["sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped", bags.GAIT_TYPE]
    with_wheels = {t: bags.schema_text(t) for t in wanted}
    repo_msgs = bags.REPO_ROOT / "msgs" / "msg"
    monkeypatch.setattr(
        bags, "_msg_dirs", lambda pkg: [repo_msgs] if pkg == "rollover_interfaces" else []
    )
    bags.clear_schema_cache()
    try:
        assert {t: bags.schema_text(t) for t in wanted} == with_wheels
        with pytest.raises(LookupError):
            bags.schema_text("visualization_msgs/msg/MarkerArray")
    finally:
        monkeypatch.undo()
        bags.clear_schema_cache()
    assert "MSG: visualization_msgs/Marker" in bags.schema_text("visualization_msgs/MarkerArray")


def test_module_imports_no_ros_python_package() -> None:
    code = (
        "import sys; import rollover.bags\n"
        "ros = {'rclpy', 'rosidl_runtime_py', 'rosidl_parser', 'std_msgs', 'builtin_interfaces',\n"
        "       'rollover_interfaces', 'rosbags', 'rosbag2_py'}\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ros))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, "PYTHONPATH": str(SRC)},
        capture_output=True,
        text=True,
        check=True,
    )
    assert out.stdout.strip() == "[]"


# --------------------------------------------------------------------------------------
# Round trips
# --------------------------------------------------------------------------------------


def test_gait_round_trip_read_gaits_and_rosbags(tmp_path: Path) -> None:
    bag = tmp_path / "sweep"
    records = write_gaits(bag, 6)
    got = bags.read_gaits(bag)
    assert len(got) == 6
    for g, want in zip(got, records, strict=True):
        assert_same_gait(g, want)
        assert g["stamp_ns"] == g["header_stamp_ns"]

    via_rosbags = rosbags_messages(bag)
    assert [t for t, _, _ in via_rosbags] == [bags.GAIT_TOPIC] * 6
    for (_, stamp, msg), g in zip(via_rosbags, got, strict=True):
        assert stamp == g["stamp_ns"]
        assert bits(msg.foot.ra) == bits(g["ra"]) and bits(msg.params.slope) == bits(g["slope"])
        assert msg.fixed_point.tobytes() == np.array(g["fixed_point"]).tobytes()
        eig = np.array(g["eigenvalues"])
        assert msg.eigenvalues_real.tobytes() == eig.real.tobytes()
        assert msg.eigenvalues_imag.tobytes() == eig.imag.tobytes()
        assert (msg.found, msg.stable, msg.status, msg.iterations, msg.message) == (
            g["found"],
            g["stable"],
            g["status"],
            g["iterations"],
            g["message"],
        )
        assert bits(msg.required_friction) == bits(g["required_friction"])
        assert msg.STATUS_NO_CONVERGENCE == 1  # constants came from the embedded schema

    # the flat record converts back to the same message
    back = bags.gait_result_msg(got[0])
    assert bags.flatten_gait(back, got[0]["stamp_ns"])["fixed_point"] == got[0]["fixed_point"]


finite = st.floats(allow_nan=False, width=64)


@settings(
    max_examples=25,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(
    fixed=st.lists(st.floats(width=64), min_size=8, max_size=8),
    eig=st.lists(st.tuples(finite, finite), max_size=8),
    scalars=st.tuples(finite, finite, finite),
    message=st.text(max_size=40),
)
def test_any_gait_round_trips_bit_for_bit(
    tmp_path_factory: pytest.TempPathFactory,
    fixed: list[float],
    eig: list[tuple[float, float]],
    scalars: tuple[float, float, float],
    message: str,
) -> None:
    bag = tmp_path_factory.mktemp("prop") / "bag"
    record = gait(0, fixed_point=fixed, eigenvalues=[complex(*e) for e in eig], message=message)
    record["velocity"], record["cot"], record["residual"] = scalars
    with bags.BagWriter(bag, fsync=False) as writer:
        writer.write_gait(record, stamp_ns=42)
    (got,) = bags.read_gaits(bag)
    assert [bits(v) for v in got["fixed_point"]] == [bits(v) for v in fixed]
    assert [(bits(c.real), bits(c.imag)) for c in got["eigenvalues"]] == [
        (bits(r), bits(i)) for r, i in eig
    ]
    assert [bits(got[k]) for k in ("velocity", "cot", "residual")] == [bits(v) for v in scalars]
    assert got["message"] == message


def test_joint_state_and_wrench_round_trip(tmp_path: Path) -> None:
    bag = tmp_path / "sim"
    names = ["stance_hip", "swing_hip", "stance_knee", "swing_knee"]
    with bags.BagWriter(bag, sync_every_s=60.0) as writer:
        for k in range(20):
            stamp = 10**9 * k + 7
            header = {"stamp": {"sec": k, "nanosec": 7}, "frame_id": "world"}
            q = np.linspace(0.0, 1.0, 4) * k / 3.0
            writer.write(
                "/joint_states",
                "sensor_msgs/msg/JointState",
                {
                    "header": header,
                    "name": names,
                    "position": q,
                    "velocity": -q,
                    "effort": np.zeros(4, dtype=np.float32),
                },
                stamp,
            )
            writer.write(
                "/foot_wrench",
                "geometry_msgs/WrenchStamped",
                {
                    "header": header,
                    "wrench": {
                        "force": {"x": np.float64(k / 9), "y": 800.0 + k},
                        "torque": {"z": -1e-300},
                    },
                },
                stamp + 1,
            )
    js = list(bags.read_messages(bag, ["/joint_states"]))
    assert len(js) == 20
    assert js[5].msg["name"] == names
    assert js[5].msg["position"] == (np.linspace(0.0, 1.0, 4) * 5 / 3.0).tolist()
    assert js[5].type_name == "sensor_msgs/msg/JointState"

    table = bags.read_table(bag, "/foot_wrench")
    assert table["wrench.force.x"].tolist() == [k / 9 for k in range(20)]
    assert table["header.frame_id"].tolist() == ["world"] * 20
    assert table["stamp_ns"].tolist() == [10**9 * k + 8 for k in range(20)]
    assert bags.read_table(bag, "/joint_states")["position"].shape == (20, 4)

    via_rosbags = rosbags_messages(bag)
    wrenches = [m for t, _, m in via_rosbags if t == "/foot_wrench"]
    assert [w.wrench.force.x for w in wrenches] == [k / 9 for k in range(20)]
    assert wrenches[3].wrench.torque.z == -1e-300
    states = [m for t, _, m in via_rosbags if t == "/joint_states"]
    assert states[19].position.tolist() == js[19].msg["position"]
    assert states[19].name == names


def test_encoding_is_strict(tmp_path: Path) -> None:
    with bags.BagWriter(tmp_path / "b") as writer:
        with pytest.raises(ValueError, match="unknown field"):
            writer.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, {"fixed_pont": [0.0] * 8})
        with pytest.raises(ValueError, match="exactly 8"):
            writer.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, {"fixed_point": [0.0] * 7})
        with pytest.raises(ValueError, match="has type"):
            writer.write(bags.GAIT_TOPIC, "std_msgs/msg/String", {"data": "x"})
        writer.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, {"fixed_point": np.arange(8.0)})
    assert bags.read_gaits(tmp_path / "b")[0]["fixed_point"] == list(np.arange(8.0))
    with pytest.raises(FileExistsError):
        bags.BagWriter(tmp_path / "b")


def test_sweep_info_header(tmp_path: Path) -> None:
    bag = tmp_path / "sweep"
    info = {
        "ra": np.linspace(0.01, 0.4, 5),
        "rb": [0.1, 0.2],
        "slopes": [-0.035],
        "params": {"hip_mass": 80.0, "use_defaults": True},
    }
    with bags.BagWriter(bag, metadata={"tool": "rollover sweep", "grid_points": 10}) as writer:
        writer.write_sweep_info(info)
        writer.write_gait(gait(0))
    (got,) = bags.read_sweep_info(bag)
    assert got["ra"] == info["ra"].tolist() and got["params"] == info["params"]
    first = next(iter(bags.read_messages(bag)))
    assert (first.topic, first.type_name) == (bags.SWEEP_INFO_TOPIC, bags.SWEEP_INFO_TYPE)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["custom_data"] == {"tool": "rollover sweep", "grid_points": "10"}
    qos = {
        t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
        for t in meta["topics_with_message_count"]
    }
    assert qos[bags.SWEEP_INFO_TOPIC]["durability"] == "transient_local"


# --------------------------------------------------------------------------------------
# metadata.yaml
# --------------------------------------------------------------------------------------


def key_tree(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: key_tree(v) for k, v in value.items()}
    if isinstance(value, list) and value and isinstance(value[0], dict):
        return [key_tree(value[0])]
    return None


def test_metadata_yaml_is_rosbag2_v9(tmp_path: Path) -> None:
    bag = tmp_path / "meta"
    with bags.BagWriter(bag) as writer:
        writer.write_sweep_info({"n": 3}, stamp_ns=100)
        for i in range(3):
            writer.write_gait(gait(i), stamp_ns=200 + i)
        writer.write("/clock", "rosgraph_msgs/msg/Clock", {"clock": {"sec": 1}}, 300)
    text = (bag / "metadata.yaml").read_text()
    assert text.startswith("rosbag2_bagfile_information:\n  version: 9\n")
    assert "custom_data: ~" in text and 'type_description_hash: ""' in text
    meta = yaml.safe_load(text)["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap"
    assert meta["ros_distro"] == "jazzy"
    assert meta["message_count"] == 5
    assert meta["starting_time"] == {"nanoseconds_since_epoch": 100}
    assert meta["duration"] == {"nanoseconds": 200}
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    assert counts == {bags.SWEEP_INFO_TOPIC: 1, bags.GAIT_TOPIC: 3, "/clock": 1}
    for topic in meta["topics_with_message_count"]:
        assert topic["topic_metadata"]["serialization_format"] == "cdr"
        assert isinstance(topic["topic_metadata"]["offered_qos_profiles"], list)
    assert meta["relative_file_paths"] == ["meta_0.mcap"]
    assert meta["files"] == [
        {
            "path": "meta_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": 100},
            "duration": {"nanoseconds": 200},
            "message_count": 5,
        }
    ]
    assert (meta["compression_format"], meta["compression_mode"]) == ("", "")

    # same keys, at every level, as rosbags' own version-9 writer produces
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    ref = tmp_path / "ref"
    with Writer(ref, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection(
            "/clock",
            "rosgraph_msgs/msg/Clock",
            typestore=store,
            offered_qos_profiles=[_rosbags_qos()],
        )
        clock = store.types["rosgraph_msgs/msg/Clock"](
            store.types["builtin_interfaces/msg/Time"](1, 0)
        )
        writer.write(conn, 1, store.serialize_cdr(clock, "rosgraph_msgs/msg/Clock"))
    ref_meta = yaml.safe_load((ref / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ref_meta["custom_data"] = meta["custom_data"]
    assert key_tree(meta) == key_tree(ref_meta)

    info = bags.bag_info(bag)
    assert info["metadata_consistent"] and info["complete"] and info["message_count"] == 5
    assert (
        "Topic: /rollover/gait_results | Type: rollover_interfaces/msg/GaitResult | Count: 3"
        in (bags.format_bag_info(info))
    )


def _rosbags_qos() -> Any:
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    inf = QosTime(9223372036, 854775807)
    return Qos(
        QosHistory.KEEP_LAST,
        10,
        QosReliability.RELIABLE,
        QosDurability.VOLATILE,
        inf,
        inf,
        QosLiveliness.AUTOMATIC,
        inf,
        False,
    )


# --------------------------------------------------------------------------------------
# Crash safety, repair, resume
# --------------------------------------------------------------------------------------

CHILD_LOOP = """
writer = bags.BagWriter(sys.argv[1], resume=sys.argv[2] == "resume", metadata={"run": "killed"})
for i in range(int(sys.argv[3]), 1_000_000):
    writer.write_gait(gait(i), stamp_ns=1_700_000_000_000_000_000 + i * 1000)
    print(i + 1, flush=True)  # written, flushed and fsynced
"""


def child_script() -> str:
    """A writer script that makes the same records as ``gait``."""
    tricky = repr(TRICKY).replace("inf", "math.inf")
    return (
        f"from __future__ import annotations\nimport math, sys\nfrom rollover import bags\n"
        f"TRICKY = {tricky}\n\n"
        f"{inspect.getsource(gait)}{CHILD_LOOP}"
    )


def kill_writer_after(bag: Path, n: int, *, resume: bool = False, start: int = 0) -> int:
    """Run a writer in a subprocess; SIGKILL it once it reported ``n`` durable messages."""
    script = bag.parent / f"writer_{bag.name}.py"
    script.write_text(child_script())
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    args = [sys.executable, str(script), str(bag), "resume" if resume else "new", str(start)]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=env)
    assert proc.stdout is not None
    reported = 0
    try:
        for line in proc.stdout:
            reported = int(line) - start
            if reported >= n:
                break
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert reported >= n
    return reported


def test_killed_writer_leaves_readable_bag_and_repair_fixes_it(tmp_path: Path) -> None:
    bag = tmp_path / "killed"
    n = kill_writer_after(bag, 25)
    mcap = bag / "killed_0.mcap"

    got = bags.read_gaits(bag)  # tolerant reader: no footer, maybe a torn last record
    assert len(got) >= n
    for i, g in enumerate(got):
        assert_same_gait(g, gait(i))
    assert not bags.bag_info(bag)["complete"]
    with pytest.raises(Exception, match="magic"):  # rosbags needs the footer
        rosbags_messages(bag)

    (bag / "metadata.yaml").unlink()
    summary = bags.repair(bag)
    assert summary["files"][0]["rewritten"] and summary["message_count"] == len(got)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["message_count"] == len(got) and meta["relative_file_paths"] == [mcap.name]
    assert meta["custom_data"] == {"run": "killed"}  # recovered from the MCAP itself
    assert bags._has_footer(mcap)

    via_rosbags = rosbags_messages(bag)
    assert len(via_rosbags) == len(got)
    assert [bits(m.velocity) for _, _, m in via_rosbags] == [bits(g["velocity"]) for g in got]
    assert bags.read_gaits(bag) == got
    again = bags.repair(bag)  # idempotent
    assert not again["files"][0]["rewritten"] and again["message_count"] == len(got)


def test_resume_after_kill_appends_a_file(tmp_path: Path) -> None:
    bag = tmp_path / "sweep"
    kill_writer_after(bag, 10)
    first = len(bags.read_gaits(bag))
    with bags.BagWriter(bag, resume=True) as writer:
        done = writer.existing_keys()
        assert done == {
            bags.gait_key(g["ra"], g["rb"], g["slope"]) for g in map(gait, range(first))
        }
        for i in range(first, first + 5):
            record = gait(i)
            assert bags.gait_key(record["ra"], record["rb"], record["slope"]) not in done
            writer.write_gait(record, stamp_ns=1_700_000_000_000_000_000 + i * 1000)
        assert len(writer.existing_keys()) == first + 5
    assert sorted(p.name for p in bag.glob("*.mcap")) == ["sweep_0.mcap", "sweep_1.mcap"]
    got = bags.read_gaits(bag)
    assert len(got) == first + 5
    for i, g in enumerate(got):
        assert_same_gait(g, gait(i))
    assert len(rosbags_messages(bag)) == first + 5
    assert bags.bag_info(bag)["metadata_consistent"]


def test_resume_clean_bag_gives_union(tmp_path: Path) -> None:
    bag = tmp_path / "grid"
    write_gaits(bag, 3, metadata={"grid": "a"})
    write_gaits(bag, 2, start=3, resume=True, metadata={"part": 2})
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["relative_file_paths"] == ["grid_0.mcap", "grid_1.mcap"]
    assert [f["message_count"] for f in meta["files"]] == [3, 2]
    assert meta["message_count"] == 5 and meta["custom_data"] == {"grid": "a", "part": "2"}
    assert [g["iterations"] for g in bags.read_gaits(bag)] == [7, 8, 9, 10, 11]
    assert len(bags.existing_keys(bag)) == 5
    with AnyReader([bag]) as reader:
        assert reader.message_count == 5
        assert len(list(reader.messages())) == 5


def test_every_truncation_point_reads_a_prefix(tmp_path: Path) -> None:
    bag = tmp_path / "t"
    records = write_gaits(bag, 4, fsync=False)
    data = (bag / "t_0.mcap").read_bytes()
    cut_file = tmp_path / "cut.mcap"
    counts = []
    for cut in [*range(0, len(data), 23), len(data) - 1, len(data)]:
        cut_file.write_bytes(data[:cut])
        got = bags.read_gaits(cut_file)
        for g, want in zip(got, records, strict=False):
            assert_same_gait(g, want)
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] == 4 and counts[0] == 0
    assert set(counts) == {0, 1, 2, 3, 4}

    # garbage after a torn write (zeros from a lost page) is also cut off, and repaired
    cut_file.write_bytes(data[: len(data) // 2] + b"\0" * 300)
    n = len(bags.read_gaits(cut_file))
    bags.repair(cut_file)
    assert bags._has_footer(cut_file) and len(bags.read_gaits(cut_file)) == n
    with AnyReader([cut_file]) as reader:
        assert len(list(reader.messages())) == n


def test_repair_refuses_a_live_bag(tmp_path: Path) -> None:
    bag = tmp_path / "live"
    with bags.BagWriter(bag) as writer:
        writer.write_gait(gait(0))
        with pytest.raises(bags.BagBusyError):
            bags.repair(bag)
        assert len(bags.read_gaits(bag)) == 1  # readable while being written
    shutil.rmtree(bag)


def test_cdr_interoperates_with_rclpy(tmp_path: Path) -> None:
    serialization = pytest.importorskip("rclpy.serialization")
    interfaces = pytest.importorskip("rollover_interfaces.msg")
    from sensor_msgs.msg import JointState

    ros_gait = interfaces.GaitResult()
    ros_gait.foot.ra, ros_gait.foot.rb, ros_gait.params.slope = 0.2, 0.05, -0.03
    ros_gait.fixed_point = np.array(TRICKY)
    ros_gait.eigenvalues_real, ros_gait.eigenvalues_imag = [0.5, 0.5], [0.25, -0.25]
    ros_gait.status, ros_gait.message = interfaces.GaitResult.STATUS_FALL, "fell ✗"
    ros_gait.iterations, ros_gait.cot = 12, 1.0 / 3.0
    joints = JointState(name=["hip"], position=[1.5], velocity=[-2.0])
    joints.header.stamp.sec, joints.header.frame_id = 12, "world"

    bag = tmp_path / "interop"
    with bags.BagWriter(bag) as writer:
        # a recorder's raw=True subscription hands over rclpy's CDR bytes ...
        writer.write_raw(bags.GAIT_TOPIC, bags.GAIT_TYPE, serialization.serialize_message(ros_gait))
        writer.write_raw(
            "/joint_states", "sensor_msgs/JointState", serialization.serialize_message(joints)
        )
        # ... and ROS message objects can be written directly
        writer.write(bags.GAIT_TOPIC, bags.GAIT_TYPE, ros_gait)
        assert writer.existing_keys() == {bags.gait_key(0.2, 0.05, -0.03)}
    first, second = bags.read_gaits(bag)
    assert first.pop("stamp_ns") <= second.pop("stamp_ns") and first == second
    assert_same_gait(first, {"ra": 0.2, "rb": 0.05, "slope": -0.03, "fixed_point": TRICKY,
                             "eigenvalues": [0.5 + 0.25j, 0.5 - 0.25j], "status": 3,
                             "message": "fell ✗", "iterations": 12, "cot": 1.0 / 3.0})  # fmt: skip

    # what this module encodes, rclpy decodes to the same message
    for topic_msg in bags.read_messages(bag):
        ros_type = type(ros_gait) if topic_msg.topic == bags.GAIT_TOPIC else JointState
        encoded = bags._encoder(topic_msg.type_name, bags.schema_text(topic_msg.type_name))(
            bags.to_plain(topic_msg.type_name, topic_msg.msg)
        )
        assert serialization.deserialize_message(encoded, ros_type) == (
            ros_gait if ros_type is not JointState else joints
        )
