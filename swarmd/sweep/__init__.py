"""``swarmd sweep``: Monte-Carlo studies of missions (issue 13). A study (``study``) is a base
mission, axes of mission fields and a number of seeds; ``grid`` expands it into runs, ``run``
flies one run into one row, ``engine`` runs them (serially, on a process pool or on Dask),
``store`` keeps the rows (CSV as they finish, Parquet at the end), ``progress`` shows them and
``report`` plots them. The pure parts (fields, study, grid, report's statistics) do no I/O."""
