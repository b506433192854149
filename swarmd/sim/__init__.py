"""The offline simulator: the mission flown by the model core, tick after tick."""
