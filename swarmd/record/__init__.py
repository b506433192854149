"""What a run leaves behind, shared by the offline simulator and the live daemon: metrics, the
trajectory, the output files and the figures."""
