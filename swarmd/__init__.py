"""swarmd: a MAVLink swarm mission service flying the bio-inspired predator-prey guidance of
"Biologically Based Control of a Fleet of Unmanned Aerial Vehicles Facing Multiple Threats"."""

__version__ = "0.1.0"
