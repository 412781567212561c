"""Demonstration datasets in LIBERO's HDF5 layout: scripted-expert generation, one reader for all files.

``python -m mugil_envs.demos generate --suite LIBERO-Object --demos-per-task 20 --out DIR``;
``mugil_envs.demos.load(path)`` opens official LIBERO files and ours alike.
"""

from mugil_envs.demos.io import DemoFile, DemoFileError, arrays, find_demo_files, load, write_demo_file

__all__ = ["DemoFile", "DemoFileError", "arrays", "find_demo_files", "load", "write_demo_file"]
