"""`mjcf_text`: a spec as one self-contained MJCF document (meshes inline), e.g. for an MCAP attachment.

MuJoCo writes it (`MjSpec.to_file`), except the numbers of the meshes whose vertices and faces the caller still
holds as arrays (the racks: `builder.rack_meshes`), which are written here in MuJoCo's own number format, into the
same document.  On paper-10 the racks' 13,200 numbers are ~85 % of the document's cost through MuJoCo's stream
formatting (2.0 of 2.4 ms), and read back out of the spec (`MjSpec.meshes[i].uservert`, one element at a time)
they would cost more again; formatted here, each distinct vertex value once (a map's racks hold ~130 of them), the
whole document costs ~45 % of MuJoCo's on paper-10 and ~35 % on paper-30 (2.0 against 4.6 ms and 8 against 23 ms,
side by side on a busy machine).  The document is MuJoCo's text byte for byte
(tests/test_mujoco_builder.py compares the two): each float as MuJoCo's XML writer writes a float32 (C's ``%g``:
six significant digits; a whole number within int32 as an integer; a value within 1e-12 of the largest magnitude of
its array as 0), each face index as an integer.  Values outside what that comparison covers (magnitudes of 1e9 or
more) leave their mesh to MuJoCo.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import mujoco
import numpy as np

MeshArrays = tuple[np.ndarray, np.ndarray]
"""A mesh as the spec was given it: vertices (n, 3) and faces (m, 3), in the order given."""

_LARGEST = 1e9
"""Vertex magnitudes this module formats (above it MuJoCo switches between its integer and %g forms)."""


def mjcf_text(spec: mujoco.MjSpec, meshes: Mapping[str, MeshArrays] | None = None) -> str:
    """`spec` (compiled) as one MJCF document; `meshes` (name -> arrays) the data some of its meshes were built
    from, which must be what the spec holds (a ValueError where their sizes differ)."""
    if not meshes:
        return _written(spec)
    spec = spec.copy()  # the caller's spec keeps its meshes
    for name, (vertices, faces) in meshes.items():
        mesh = spec.mesh(name)
        if mesh is None or len(mesh.uservert) != vertices.size or len(mesh.userface) != faces.size:
            raise ValueError(f"mesh {name!r} is not the spec's: {vertices.size} vertex and {faces.size} face numbers "
                             "given")
    inline = dict(zip(meshes, _attributes(list(meshes.values())), strict=True))
    for name, attributes in inline.items():
        if attributes is not None:
            mesh = spec.mesh(name)
            mesh.uservert, mesh.userface = [], []
    text = _written(spec)
    for name, attributes in inline.items():
        if attributes is not None:
            tag = f'<mesh name="{name}"'
            at = text.index(tag) + len(tag)
            text = text[:at] + attributes + text[at:]
    return text


def _attributes(meshes: list[MeshArrays]) -> list[str | None]:
    """Each mesh's ``vertex`` and ``face`` attributes as MuJoCo writes them (module doc), None for one without
    vertices or with values outside the range checked against MuJoCo.  Every distinct vertex value of all of them is
    formatted once, and each face index once."""
    vertices = [np.asarray(v, dtype=np.float32).ravel().astype(np.float64) for v, _ in meshes]
    faces = [np.asarray(f).ravel() for _, f in meshes]
    values = np.concatenate(vertices)
    distinct, where = np.unique(values, return_inverse=True)
    shown = np.array([f"{value:g}" if not value.is_integer() else str(int(value)) for value in distinct.tolist()],
                     dtype=object)
    indices = np.concatenate(faces)
    names = np.array(list(map(str, range(int(indices.max()) + 1 if indices.size else 0))), dtype=object)
    out, start = [], 0
    for flat, face in zip(vertices, faces, strict=True):
        stop = start + flat.size
        largest = float(np.abs(flat).max()) if flat.size else 0.0
        if not flat.size or not largest < _LARGEST or (face.size and int(face.min()) < 0):
            out.append(None)
        else:
            text = shown[where[start:stop]]
            text[np.abs(flat) <= 1e-12 * largest] = "0"  # MuJoCo's zero: tiny against the array's largest value
            out.append(f' vertex="{" ".join(text.tolist())}" face="{" ".join(names[face].tolist())}"')
        start = stop
    return out


def _written(spec: mujoco.MjSpec) -> str:
    """MuJoCo's document of `spec`, written with `MjSpec.to_file` and read back: the same text as
    `MjSpec.to_xml()`, which compiles the spec again first (2.7 against 7.3 ms on paper-10).  Where the OS has
    anonymous in-memory files (Linux) it is written to one, which no file system sees (2.0 against 2.2 ms with a
    folder in /dev/shm, which cost 2.3 against 2.8 ms and ~6 ms of wall time on a busy disk against the default
    temporary folder); elsewhere to a temporary folder."""
    if hasattr(os, "memfd_create") and os.path.isdir("/proc/self/fd"):
        fd = os.memfd_create("mjcf")
        try:
            spec.to_file(f"/proc/self/fd/{fd}")
            return os.pread(fd, os.fstat(fd).st_size, 0).decode("utf-8")
        finally:
            os.close(fd)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "world.xml"
        spec.to_file(str(path))
        return path.read_text(encoding="utf-8")
