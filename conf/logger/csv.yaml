# CSV files under <run dir>/logs/scalars/<name>.csv
backend: csv
