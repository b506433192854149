"""The paper's model as pure, vectorised functions over numpy arrays.

Nothing in this package opens a socket, reads a clock, logs or keeps module state; ``dt`` and
random draws are passed in. Everything else in swarmd (missions, simulator, MAVLink, MQTT) wraps it.

World frame: x east, y north (metres), headings counter-clockwise from +x (radians), as in the
paper's eq. (1).
"""
