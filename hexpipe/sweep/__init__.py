"""`hexpipe sweep`: many `hexpipe train` runs on Ray Tune (local or a cluster), Optuna search."""
