"""Uploading a mission over MQTT and waiting for swarmd's verdict on ``mission/status``."""

from __future__ import annotations

import asyncio
import hashlib
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from swarmd.mqtt.connection import client_id, connect
from swarmd.mqtt.payloads import MissionStatus, SwarmStatus
from swarmd.mqtt.settings import MqttSettings
from swarmd.mqtt.topics import MISSION, MISSION_STATUS, STATUS, topic_name

VERDICTS = ("queued", "flying", "duplicate", "rejected")  # what swarmd answers an upload with
ID_CHARS = re.compile(r"[^A-Za-z0-9_.:@-]+")


def default_id(path: Path, content: bytes) -> str:
    """'fig10-formation-1a2b3c4d': the file's stem and a short hash of its bytes, so that the
    same file is the same upload (flown once) and an edited one is a new upload."""
    stem = ID_CHARS.sub("-", path.stem).strip("-")[:100] or "mission"
    return f"{stem}-{hashlib.sha256(content).hexdigest()[:8]}"


@dataclass(frozen=True, slots=True)
class Verdict:
    """swarmd's answer (None: none in time) and the swarm's last ``status`` (None: unknown)."""

    status: MissionStatus | None
    swarm: str | None


async def upload(
    settings: MqttSettings, mission_id: str, mission: dict[str, Any], timeout: float
) -> Verdict:
    """Publish ``{"id": mission_id, "mission": mission}`` and wait up to ``timeout`` seconds
    for its verdict. Raises ``LinkError`` if the broker cannot be reached."""
    prefix = settings.prefix
    status_topic = topic_name(prefix, STATUS.suffix)
    verdict_topic = topic_name(prefix, MISSION_STATUS.suffix)
    payload = json.dumps({"id": mission_id, "mission": mission}).encode()
    swarm: str | None = None
    async with connect(settings, client_id(settings, "upload")) as conn:
        # Subscribed first, so the answer cannot come before we listen; the retained status
        # of an earlier upload comes flagged as retained and is not the answer.
        await conn.subscribe(status_topic, verdict_topic)
        await conn.publish(topic_name(prefix, MISSION.suffix), payload, qos=1, retain=False)
        try:
            async with asyncio.timeout(timeout):
                async for message in conn.messages():
                    if message.topic == status_topic:
                        swarm = _swarm_status(message.payload)
                        continue
                    answer = _answer(message.payload, mission_id)
                    if answer is not None and not message.retained:
                        return Verdict(answer, swarm)
        except TimeoutError:
            pass
    return Verdict(None, swarm)


def _swarm_status(payload: bytes) -> str | None:
    try:
        return SwarmStatus.model_validate_json(payload).root
    except ValidationError:
        return None


def _answer(payload: bytes, mission_id: str) -> MissionStatus | None:
    """The verdict on our upload, or None for anything else on mission/status."""
    try:
        status = MissionStatus.model_validate_json(payload)
    except ValidationError:
        return None
    return status if status.id == mission_id and status.state in VERDICTS else None
