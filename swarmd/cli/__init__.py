"""The command lines, in one place: ``swarmd`` (``main``) and its subcommands, one module each,
and the argparse types that sim-autopilot's command line shares. Thin: parse, build settings,
call library functions, print."""
