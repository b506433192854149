"""The paper's model, each law written once: compiled functions over numpy arrays.

Every law is a numba function (swarmd.core.jit.njit), written to be read: one law a function, the
equation cited, the reasoning in its docstring. The offline simulator and the live daemon fly the
same functions; NUMBA_DISABLE_JIT=1 runs them as plain Python, to step through with a debugger.
Parameters reach the laws by name, as a numpy record derived from the dataclasses of `params`.

Nothing in this package opens a socket, reads a clock, logs or keeps module state; ``dt`` and
random draws are passed in. Everything else in swarmd (missions, simulator, MAVLink, MQTT) wraps
it. The independent oracles the laws are tested against live in tests/oracle/.

World frame: x east, y north (metres), headings counter-clockwise from +x (radians), as in the
paper's eq. (1).
"""
