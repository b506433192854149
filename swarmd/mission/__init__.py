"""Mission files: the pydantic format (``model``), reading and validating them (``load``), and
their one-time conversion into the core's plain parameters and initial poses (``convert``)."""

from swarmd.mission.convert import (
    fleet_poses,
    predator_poses,
    target_pose,
    world_params,
)
from swarmd.mission.load import load_mission, mission_from_data, parse_mission
from swarmd.mission.model import (
    Duplication,
    Fault,
    Latency,
    LinkSilence,
    Mission,
    PacketLoss,
    ProcessDeath,
    mission_json_schema,
)

__all__ = [
    "Duplication",
    "Fault",
    "Latency",
    "LinkSilence",
    "Mission",
    "PacketLoss",
    "ProcessDeath",
    "fleet_poses",
    "load_mission",
    "mission_from_data",
    "mission_json_schema",
    "parse_mission",
    "predator_poses",
    "target_pose",
    "world_params",
]
