"""The swarm console: a browser page served by swarmd (CONSOLE.md holds the contract between
the server and the page). Another view of what MQTT publishes, never part of the tick."""
