"""`swarmd replay`'s feed: a flight recorded by `swarmd simulate` shown tick for tick as it was
recorded, each page playing on its own, and a bad control message answered and ignored."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import numpy as np
import pytest

from swarmd.cli.main import main
from swarmd.errors import ConfigError
from swarmd.web.frames import decode
from swarmd.web.replay import Replay, load

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def flown(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """attack.json, 20 s, as `swarmd simulate` writes it."""
    folder = tmp_path_factory.mktemp("attack")
    data = json.loads((ROOT / "missions" / "attack.json").read_text())
    data["duration"] = 20.0
    mission = folder / "attack-short.json"
    mission.write_text(json.dumps(data))
    out = folder / "out"
    assert main(["simulate", str(mission), "--out", str(out), "--no-figures", "--quiet"]) == 0
    return out


def drain(page_texts: asyncio.Queue[str]) -> list[dict[str, object]]:
    got = []
    while not page_texts.empty():
        got.append(json.loads(page_texts.get_nowait()))
    return got


def test_a_simulated_flight_is_shown_as_it_was_recorded(flown: Path) -> None:
    rec = load(flown)
    assert rec.mission.name == "attack"
    assert rec.mission.duration == 20.0
    z = np.load(flown / "trajectory.npz")
    replay = Replay(rec)
    for k in (0, 57, z["t"].size - 1):
        f = decode(replay.encoded(replay.frame_at(k)))
        assert f.t == z["t"][k]
        np.testing.assert_allclose(f.pose, z["fleet_pose"][k], atol=1e-4)
        np.testing.assert_array_equal(f.mode, z["fleet_mode"][k])
        np.testing.assert_allclose(f.pred_pose, z["predator_pose"][k], atol=1e-4)


def test_each_page_plays_seeks_and_refuses_on_its_own(flown: Path) -> None:
    async def go() -> None:
        replay = Replay(load(flown))
        a, b = replay.join(), replay.join()
        first = drain(a.texts)
        assert [m["type"] for m in first][:2] == ["fleet", "replay"]
        assert replay.handle(a, {"type": "seek", "t": 12.34}) is None
        assert a.frame is not None
        assert a.frame.t == pytest.approx(12.4)
        assert b.frame is not None
        assert b.frame.t == 0.0
        for bad, error in (
            ({"type": "speed", "speed": 0}, "speed: must be a number in [0.1, 100]"),
            ({"type": "speed", "speed": True}, "speed: must be a number"),
            ({"type": "seek", "t": "soon"}, "seek: 't' must be a number"),
            ({"type": "play", "extra": 1}, "play: takes no other key"),
            ({"type": "fly"}, "message 'fly': expected play, pause, speed or seek"),
        ):
            said = replay.handle(a, bad)
            assert said is not None
            assert said.startswith(error), said
        assert a.frame.t == pytest.approx(12.4)
        replay.handle(b, {"type": "speed", "speed": 10})
        replay.handle(b, {"type": "play"})
        await asyncio.sleep(0.5)
        assert b.frame is not None
        assert b.frame.t > 2.0
        assert a.frame is not None
        assert a.frame.t == pytest.approx(12.4)
        replay.leave(a)
        replay.leave(b)

    asyncio.run(go())


def test_what_cannot_be_replayed_says_why(tmp_path: Path, flown: Path) -> None:
    with pytest.raises(ConfigError, match="nothing to replay"):
        load(tmp_path)
    (tmp_path / "trajectory.npz").write_bytes((flown / "trajectory.npz").read_bytes())
    with pytest.raises(ConfigError, match=r"no mission\.json: say which mission with --mission"):
        load(tmp_path)
