"""Side-by-side comparison of fem_core and Exudyn: CLI, tables, figures, report, baselines."""
