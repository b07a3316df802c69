"""The apps' logic, one module each; the scripts at the repository root are their Hydra entry points:
`train` (train.py), `evaluate` (evaluate.py), `drive` (drive.py), `export` (export.py)."""
