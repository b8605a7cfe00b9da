"""Run output: atomic files, VTU/PVD particle series, series.csv, run.json."""
