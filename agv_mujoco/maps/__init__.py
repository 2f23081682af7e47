"""Grid maps: the `Layout` type, map specs and generators, shortest paths, ray casting on a grid, and drawing.

Shipped maps live in ``data/`` as package data. Nothing here simulates or learns; worlds and envs build on it.
"""
