"""Fleet scale: many end-of-line logs grouped into diagnosis sets, diagnosed on Dask, summarised in HTML.

    generate.py  synthetic production fleet with a concealed drifting fault (truth kept apart)
    sets.py      logs -> diagnosis sets by a metadata key (unit serial, rig, ...)
    presets.py   named DiagnoseOptions presets (fleet-fast)
    task.py      one set -> one result row (runs on a Dask worker)
    results.py   the RESULTS.parquet table: schema, atomic rewrite, resume
    run.py       the Dask driver: LocalCluster or an existing scheduler, progress, Ctrl-C
    report.py    the HTML summary (index.html + PNGs + per-set pages)
"""
