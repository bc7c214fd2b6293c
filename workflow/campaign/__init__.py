"""Campaign machinery: the experiments schema and key paths, run specs and their identity,
the executor (joblib or Dask), run files, the campaign dataset and the progress display.
"""
