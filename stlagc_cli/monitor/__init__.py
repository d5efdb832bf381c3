"""The independent STL monitor: exact robustness of every task from a sampled run (imports nothing of the package)."""
