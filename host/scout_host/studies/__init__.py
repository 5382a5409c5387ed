"""The simulation studies of the cooperative SDRE study, reproduced: `scout-host study NAME`.

cases.py lists the cases (each a table of ours beside the study's numbers); tasks.py is the
picklable unit of work (one closed-loop run, summarised); runner.py runs many of them on a local
process pool or a Dask cluster; report.py writes the table, results.json and the figures.
"""
