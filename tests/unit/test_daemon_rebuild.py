"""A live mission's outputs rebuilt from disk: the tick journal the daemon appends as it flies
gives back the trajectory and the metrics the daemon itself made (every tick folded again through
the same accumulator), what it does not hold said null; a journal cut short by a kill is read up
to its last whole line; a bad or hostile one is an error naming the file and line; a tlog alone
gives each vehicle's poses on swarmd's setpoint ticks. The daemon flies a ScriptedFleet in
memory (tests/fakes.py)."""

from __future__ import annotations

import base64
import json
import logging
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from swarmd.daemon.rebuild import from_journal, from_tlog
from swarmd.daemon.ticklog import TickWriter, read
from swarmd.daemon.tlog import Tlog
from swarmd.errors import ConfigError
from swarmd.mission import Mission
from tests.fakes import GCS_ADDR, Harness
from tests.integration.small import small_mission

# What the journal holds again exactly (the rest: null, or not journalled).
SAME = (
    "steps", "sim_time_s", "fleet_size", "survivors", "inactivated", "spacing_compliance",
    "foraging_uav_ticks", "spacing_compliance_gathered", "gathered_uav_ticks",
    "spacing_compliance_reuniting", "reuniting_uav_ticks", "min_separation",
    "predator_min_target_distance", "predator_min_separation", "max_clusters",
    "final_clusters", "time_to_target_s", "last_attack_end_s", "transient_s", "ticks",
    "late_ticks", "tick_latency_ms_p50", "tick_latency_ms_p99", "tick_behind_ms_max",
    "vehicles_flown", "mission", "seed",
)  # fmt: skip


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """A small mission flown to its duration, journalled and tlogged."""
    out = tmp_path_factory.mktemp("flown")
    journals: list[TickWriter] = []

    def ticklog(mission_id: str, mission: Mission) -> TickWriter:
        journals.append(TickWriter(out / "ticks.jsonl", mission_id, mission).__enter__())
        return journals[-1]

    async def script(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    with Tlog(out / "flight.tlog") as tlog:
        h = Harness(small_mission("journalled", 4.0), ticklog=ticklog, tlog=tlog).fly(script)
    ((_, result),) = h.done
    journals[0].end(result.metrics["ended"])
    journals[0].close()
    return {"out": out, "result": result, "keys": list(h.daemon.sortie.sysid_of)}


def test_the_journal_gives_back_the_daemons_own_trajectory_and_metrics(
    flown: dict[str, Any],
) -> None:
    result = flown["result"]
    journal = read(flown["out"] / "ticks.jsonl")
    assert journal.ended == "duration"
    assert not journal.cut
    metrics, traj = from_journal(journal)
    assert metrics["steps"] == len(journal.ticks) > 10
    for key in SAME:
        assert metrics[key] == result.metrics[key], key
    live = result.trajectory
    for name in ("t", "fleet_pose", "fleet_mode", "fleet_cluster", "predator_pose",
                 "target_pose", "fleet_terminated"):  # fmt: skip
        np.testing.assert_array_equal(getattr(traj, name), getattr(live, name), err_msg=name)
    assert metrics["ended"] == "duration"
    assert metrics["system_ids"] == flown["keys"]
    for unknown in ("telemetry", "events", "wall_time_s", "estimation_error_max"):
        assert metrics[unknown] is None
        assert unknown in metrics["rebuilt"]["unknown"]
    json.dumps(metrics, allow_nan=False)  # metrics.json is NaN-free


def test_a_journal_cut_by_a_kill_is_read_to_its_last_whole_line(
    flown: dict[str, Any], tmp_path: Path
) -> None:
    text = (flown["out"] / "ticks.jsonl").read_text()
    lines = text.split("\n")
    cut = tmp_path / "ticks.jsonl"
    cut.write_text("\n".join(lines[:20]) + "\n" + lines[20][:37])  # killed mid-line, no end
    journal = read(cut)
    assert journal.cut
    assert journal.ended is None
    assert len(journal.ticks) == 18  # mission and start lines, then ticks
    metrics, traj = from_journal(journal)
    assert metrics["ended"] is None
    assert metrics["rebuilt"]["last_line_cut"]
    assert traj.t.size == 18


def _tick_line(line: str, **changes: Any) -> str:
    """A journal line with some of its keys replaced."""
    return json.dumps({**json.loads(line), **changes})


def _b64(values: list[int], dtype: str) -> str:
    return base64.b64encode(np.array(values, dtype=dtype).tobytes()).decode()


@pytest.mark.parametrize(
    ("mangle", "says"),
    [
        (lambda lines: ["{not json", *lines[1:]], "line 1: JSONDecodeError"),
        (lambda lines: ['{"kind": "mission", "format": "x"}', *lines[1:]], "not a tick journal"),
        (lambda lines: [lines[0].replace('"version":2', '"version":7'), *lines[1:]],
         "version 7"),
        (lambda lines: [lines[0].replace('"count":4', '"count":-4'), *lines[1:]],
         "line 1: the mission: fleet.count"),
        (lambda lines: [*lines[:4], _tick_line(lines[4], pose="!!"), *lines[5:]],
         "line 5: ValueError: pose: not base64"),
        (lambda lines: [*lines[:4], _tick_line(lines[4], pose=_b64([1, 2], "<f8")), *lines[5:]],
         "line 5: ValueError: pose: shape (2,), expected (4, 3)"),
        (lambda lines: [*lines[:4], _tick_line(lines[4], mode=[0, 0, 0, 0]), *lines[5:]],
         "line 5: TypeError: mode: not a base64 string"),
        (lambda lines: [*lines[:4], _tick_line(lines[4], edges=[
            _b64([99999], "<i4"), _b64([0], "<i4"), _b64([1], "<f8")]), *lines[5:]],
         "line 5: ValueError: edges: a vehicle index outside"),
        (lambda lines: [*lines[:4], "[1, 2]", *lines[5:]], "line 5: TypeError: not a JSON"),
        (lambda lines: [*lines[:4], lines[0], *lines[5:]], "line 5: ValueError: unexpected"),
    ],
)  # fmt: skip
def test_a_bad_journal_is_an_error_naming_the_file_and_line(
    flown: dict[str, Any], tmp_path: Path, mangle: Any, says: str
) -> None:
    lines = (flown["out"] / "ticks.jsonl").read_text().split("\n")
    bad = tmp_path / "ticks.jsonl"
    bad.write_text("\n".join(mangle(lines)))
    with pytest.raises(ConfigError, match=str(bad)) as err:
        read(bad)
    assert says in str(err.value)


def test_a_version_1_journal_of_json_lists_is_still_read(
    flown: dict[str, Any], tmp_path: Path
) -> None:
    """Journals written before version 2 (arrays as JSON lists) give the same ticks."""
    now = read(flown["out"] / "ticks.jsonl")
    lines = (flown["out"] / "ticks.jsonl").read_text().split("\n")
    old = [lines[0].replace('"version":2', '"version":1'), lines[1]]
    for line, tick in zip(lines[2:], now.ticks, strict=False):
        obj = json.loads(line)
        if obj["kind"] != "tick":
            old.append(line)
            continue
        for field in ("pose", "mode", "cluster", "active", "terminated", "nearest",
                      "pred_pose", "pred_seen", "target"):  # fmt: skip
            obj[field] = getattr(tick, field).tolist()
        obj["edges"] = [a.tolist() for a in tick.edges]
        old.append(json.dumps(obj))
    old += lines[2 + len(now.ticks) :]
    path = tmp_path / "ticks.jsonl"
    path.write_text("\n".join(old))
    then = read(path)
    assert then.version == 1
    assert len(then.ticks) == len(now.ticks)
    for a, b in zip(then.ticks, now.ticks, strict=True):
        np.testing.assert_array_equal(a.pose, b.pose)
        np.testing.assert_array_equal(a.nearest, b.nearest)
        np.testing.assert_array_equal(a.edges[2], b.edges[2])
        np.testing.assert_array_equal(a.mode, b.mode)


def test_a_journal_is_never_overwritten(flown: dict[str, Any]) -> None:
    path = flown["out"] / "ticks.jsonl"
    before = path.read_bytes()
    with pytest.raises(ConfigError, match="never overwritten"):
        TickWriter(path, "again", small_mission("again", 1.0)).__enter__()
    assert path.read_bytes() == before


def test_a_tlog_alone_gives_the_vehicles_poses_on_swarmds_ticks(flown: dict[str, Any]) -> None:
    journal = read(flown["out"] / "ticks.jsonl")
    metrics, traj = from_tlog(flown["out"] / "flight.tlog", journal.mission)
    assert metrics["system_ids"] == sorted(flown["keys"])
    assert metrics["spacing_compliance"] is None  # the modes are not in this tlog
    assert (traj.fleet_mode == -1).all()
    # Setpoints stream from the first bring-up on: more tlog ticks than guidance ticks, and
    # at each guidance tick the same poses as the daemon's.
    assert traj.t.size > len(journal.ticks)
    stamps = traj.t + metrics["rebuilt"]["t0_unix"]
    column = [metrics["system_ids"].index(s) for s in flown["keys"]]
    # A tick's setpoints go out after its telemetry read, no frame handled in between: its
    # batch is the first stamped at or after the read (tlog stamps: whole microseconds).
    reads = [tick.unix for tick in journal.ticks]
    for tick, after in zip(journal.ticks, [*reads[1:], np.inf], strict=True):
        k = int(np.searchsorted(stamps, tick.unix - 1e-6))
        assert stamps[k] < after
        np.testing.assert_allclose(traj.fleet_pose[k, column], tick.pose, atol=1e-6)


def test_a_tlog_without_vehicles_is_an_error(tmp_path: Path) -> None:
    empty = tmp_path / "x.tlog"
    empty.write_bytes(b"")
    with pytest.raises(ConfigError, match="no vehicle's GLOBAL_POSITION_INT"):
        from_tlog(empty, small_mission("x", 1.0))


def test_a_journal_that_cannot_be_written_stops_itself_not_the_flight(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    """/dev/full: every write fails with ENOSPC, as on a full disk."""
    full = Path("/dev/full")
    if not full.exists():
        pytest.skip("no /dev/full here")
    writer = TickWriter(tmp_path / "ticks.jsonl", "m", small_mission("m", 1.0)).__enter__()
    writer.close()
    writer._file = full.open("w", encoding="utf-8", buffering=1)  # the disk fills up
    with caplog.at_level(logging.ERROR, logger="swarmd.daemon.ticklog"):
        writer.end("duration")
        writer.end("duration")  # no second error, no exception
    assert [r.getMessage() for r in caplog.records] == [
        f"{tmp_path / 'ticks.jsonl'}: cannot write the tick journal (No space left on device): "
        "no more ticks journalled"
    ]


def test_a_tlog_with_swarmds_ground_station_reports_gives_the_swarm_modes(
    tmp_path: Path,
) -> None:
    """With a ground station, swarmd's own swm_mode / swm_clus reports are in its tlog (once a
    second): the tlog alone then says each vehicle's newest reported mode and cluster."""
    journals: list[TickWriter] = []

    def ticklog(mission_id: str, mission: Mission) -> TickWriter:
        journals.append(TickWriter(tmp_path / "ticks.jsonl", mission_id, mission).__enter__())
        return journals[-1]

    async def script(h: Harness) -> None:
        await h.until(lambda: len(h.done) == 1, "the mission ends")

    with Tlog(tmp_path / "flight.tlog") as tlog:
        reported = small_mission("reported", 4.0)
        Harness(reported, ticklog=ticklog, tlog=tlog, gcs=(GCS_ADDR,)).fly(script)
    journals[0].close()
    journal = read(tmp_path / "ticks.jsonl")
    metrics, traj = from_tlog(tmp_path / "flight.tlog", journal.mission)
    assert metrics["rebuilt"]["modes"].startswith("swarmd's swm_mode reports")
    stamps = traj.t + metrics["rebuilt"]["t0_unix"]
    said = stamps >= journal.ticks[1].unix  # the first tick's reports are out by then
    assert said.any()
    modes = {int(m) for tick in journal.ticks for m in tick.mode}
    assert set(np.unique(traj.fleet_mode[said]).tolist()) <= modes
    assert (traj.fleet_cluster[said] >= 0).all()  # every vehicle in the network
