"""Mesh files that Drake cannot read, converted once into a cache.

Drake 1.51 reads OBJ, glTF and VTK meshes; published robot descriptions mostly use STL
and COLLADA (DAE) files. :func:`convert_mesh` reads such a file with trimesh (pycollada
reads DAE for it) and writes it as Wavefront OBJ, with the materials of a DAE in an MTL
file beside it (an STL has no colour: the description's ``<material>`` colours it).
Vertices keep the file's own frame and unit, so the description's ``<origin>`` and
``scale`` apply to the OBJ exactly as they did to the source.

The cache: ``$XDG_CACHE_HOME/redres/meshes`` (``~/.cache/redres/meshes`` when unset), one
folder per source, named by the SHA-256 of the file's content and of the converter's
version. A folder is written under a temporary name and renamed into place, so parallel
runs converting the same mesh never see half a file; nothing is written beside the
user's files.

trimesh is imported only when a mesh is converted: its import is slow, and a run of a
model without such meshes need not pay for it.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import logging
import os
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from redres.models.umask import current_umask

__all__ = [
    "CONVERTIBLE_SUFFIXES",
    "DRAKE_MESH_SUFFIXES",
    "ConvertedMesh",
    "MeshConversionError",
    "convert_mesh",
    "convex_hull",
    "mesh_cache_dir",
]

#: Mesh formats Drake 1.51 reads as they are.
DRAKE_MESH_SUFFIXES = (".obj", ".gltf", ".vtk")
#: Mesh formats converted to OBJ.
CONVERTIBLE_SUFFIXES = (".stl", ".dae")
#: Bump when the written files change for the same source.
_FORMAT_VERSION = "2"
#: Decimals of the OBJ's vertex coordinates: 1e-6 of the file's unit (1 um for metres).
_DIGITS = 6


class MeshConversionError(RuntimeError):
    """A mesh file that could not be read or converted; the message says why."""


@dataclass(frozen=True)
class ConvertedMesh:
    """An OBJ file [the source's unit] converted from ``source``.

    Attributes:
      source: the STL or DAE file read.
      path: the OBJ file in the cache.
      from_cache: True when an earlier conversion was reused.
    """

    source: Path
    path: Path
    from_cache: bool


def mesh_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/redres/meshes``, or ``~/.cache/redres/meshes``."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base).expanduser() / "redres" / "meshes"


def _converter_version() -> str:
    # trimesh's version from its package metadata (what trimesh.__version__ reads):
    # every lookup of a converted mesh needs it, and importing trimesh for it would
    # make each load of a model with STL or DAE meshes pay for trimesh's slow import.
    return f"redres-mesh-{_FORMAT_VERSION};trimesh-{importlib.metadata.version('trimesh')}"


def _cache_key(source: Path, content: bytes) -> str:
    digest = hashlib.sha256()
    digest.update(_converter_version().encode())
    digest.update(b"\0" + source.suffix.lower().encode() + b"\0")
    digest.update(content)
    return digest.hexdigest()[:32]


def convert_mesh(source: str | Path, cache: str | Path | None = None) -> ConvertedMesh:
    """The OBJ conversion of the STL or DAE file ``source``, made once per content.

    Args:
      source: the mesh file.
      cache: the cache folder (default :func:`mesh_cache_dir`).

    Raises:
      MeshConversionError: the file cannot be read, holds no triangles, or the cache
        cannot be written.
    """
    source = Path(source)
    suffix = source.suffix.lower()
    if suffix not in CONVERTIBLE_SUFFIXES:
        raise MeshConversionError(f"'{suffix}' files are not converted")
    try:
        content = source.read_bytes()
    except OSError as e:
        raise MeshConversionError(f"cannot read it: {e.strerror or e}") from None
    cache = Path(cache) if cache is not None else mesh_cache_dir()
    folder = cache / _cache_key(source, content)
    obj = folder / "mesh.obj"  # the folder names the content; the file needs no name
    if obj.is_file():
        return ConvertedMesh(source, obj, True)

    with _quiet("trimesh"):
        files = _to_obj(source, obj.name)
    _store(cache, folder, obj, files)
    return ConvertedMesh(source, obj, False)


def convex_hull(source: str | Path, cache: str | Path | None = None) -> ConvertedMesh:
    """The convex hull of the mesh file ``source`` (STL, DAE, OBJ, ...) as an OBJ file,
    made once per content: a description's collision mesh as the ``Convex`` shape
    Drake's distance queries take (Drake 1.51 reads no STL; a ``Mesh`` has no signed
    distance).

    Raises:
      MeshConversionError: the file cannot be read, holds no triangles, or the cache
        cannot be written.
    """
    import trimesh
    from trimesh.exchange.obj import export_obj

    source = Path(source)
    try:
        content = source.read_bytes()
    except OSError as e:
        raise MeshConversionError(f"cannot read it: {e.strerror or e}") from None
    cache = Path(cache) if cache is not None else mesh_cache_dir()
    folder = cache / ("hull-" + _cache_key(source, content))
    obj = folder / "hull.obj"
    if obj.is_file():
        return ConvertedMesh(source, obj, True)
    with _quiet("trimesh"):
        try:
            mesh = trimesh.load(str(source), force="mesh")
            if len(mesh.faces) == 0:
                raise MeshConversionError("it holds no triangles")
            hull = mesh.convex_hull
            text = export_obj(
                hull, digits=_DIGITS, header=f"convex hull made by redres of {source.name}"
            )
        except MeshConversionError:
            raise
        except Exception as e:  # trimesh and qhull raise many types
            raise MeshConversionError(_reason(e)) from None
    _store(cache, folder, obj, {obj.name: text.encode()})
    return ConvertedMesh(source, obj, False)


def _store(cache: Path, folder: Path, obj: Path, files: dict[str, bytes]) -> None:
    """Writes ``files`` into the cache's ``folder`` at once (a temporary folder renamed
    into place); another process's copy of the same content is kept."""
    try:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=cache))
    except OSError as e:
        raise MeshConversionError(f"cannot write the cache {cache}: {e.strerror or e}") from None
    try:
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        os.chmod(tmp, 0o755 & ~current_umask())
        try:
            os.rename(tmp, folder)
        except OSError:
            if obj.is_file():
                # Another process renamed its conversion into place first: use that one.
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                # A folder of that name without the file (left by an interrupted
                # deletion, say): replace it.
                shutil.rmtree(folder)
                os.rename(tmp, folder)
    except OSError as e:
        shutil.rmtree(tmp, ignore_errors=True)
        raise MeshConversionError(f"cannot write the cache {cache}: {e.strerror or e}") from None


@contextlib.contextmanager
def _quiet(logger_name: str) -> Iterator[None]:
    """Silences a library's log below ERROR (trimesh logs a traceback when it falls
    back from scipy's sparse matrices to numpy, which is slower but right)."""
    logger = logging.getLogger(logger_name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _to_obj(source: Path, obj_name: str) -> dict[str, bytes]:
    """The OBJ file and its companions (MTL, textures) of ``source``, by file name."""
    import trimesh
    from trimesh.exchange.obj import export_obj

    try:
        loaded = trimesh.load(str(source))
    except Exception as e:  # trimesh raises many types for unreadable files
        raise MeshConversionError(_reason(e)) from None
    scene = loaded if isinstance(loaded, trimesh.Scene) else trimesh.Scene(loaded)
    triangles = sum(len(g.faces) for g in scene.geometry.values() if isinstance(g, trimesh.Trimesh))
    if triangles == 0:
        raise MeshConversionError("it holds no triangles")
    mtl_name = obj_name[: -len(".obj")] + ".mtl"
    try:
        text, companions = export_obj(
            scene,
            include_texture=True,
            return_texture=True,
            mtl_name=mtl_name,
            digits=_DIGITS,
            header=f"converted by redres from {source.name}",
        )
    except Exception as e:
        raise MeshConversionError(f"cannot write it as OBJ: {_reason(e)}") from None
    files = {obj_name: text.encode()}
    for name, data in companions.items():
        files[Path(name).name] = data if isinstance(data, bytes) else str(data).encode()
    return files


def _reason(e: Exception) -> str:
    text = str(e).strip().splitlines()
    return f"{type(e).__name__}: {text[0]}" if text else type(e).__name__
