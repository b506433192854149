"""MQTT for swarmd: settings from the command line, the topic tree and its JSON payloads, and
the bridge that publishes the swarm's state and takes uploads and commands."""
