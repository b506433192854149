"""The offline simulator: a mission flown by the pure core, with metrics, outputs and figures."""
