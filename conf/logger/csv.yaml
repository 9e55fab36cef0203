# CSV files under <run dir>/logs/scalars/<name>.csv
backend: csv
exp_name: logs
