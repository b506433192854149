"""The live daemon: the guidance flying MAVLink vehicles (swarmd run, swarmd demo)."""
