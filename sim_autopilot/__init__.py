"""sim-autopilot: simulated MAVLink autopilots flying the unicycle model of swarmd's core."""
