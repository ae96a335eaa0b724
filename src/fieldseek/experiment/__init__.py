"""Experiments: episode runner, results, metrics, studies and file I/O."""
