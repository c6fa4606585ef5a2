"""What an MJCF file brings with it, judged before MuJoCo opens any of it.

MuJoCo reads every file an MJCF names (``<include>``, meshes, textures, height fields,
skins) and allocates every asset while it compiles, before anything can be checked: an
``<include>`` of a FIFO blocks it forever, a 20000 x 20000 height field takes gigabytes.
:func:`check_mjcf_files` reads the XML of the file and of its includes (ElementTree, no
MuJoCo) and refuses, with a :class:`~dobac_pin.exceptions.ConfigError` naming the file:

- a file it names that is not a regular file (a FIFO, a device, a folder), or an include
  larger than a robot model may be (``MAX_URDF_BYTES``), or more than
  :data:`MAX_INCLUDES` includes;
- a ``name`` longer than :data:`~dobac_pin.exceptions.MAX_NAME_CHARS`;
- assets that would not fit the memory budget (:func:`~dobac_pin._validation.
  memory_budget`): each height field's samples (``nrow x ncol`` floats, or the size its
  file's header declares), each texture's pixels (``width x height``, or a PNG's
  declared size), each mesh or skin file (its size), and the ``<size memory=...>`` arena,
  counted :data:`ASSET_COPIES` times (the spec's copy, the compiled model's, and the one
  compilation makes).

A file it names that does not exist is left to MuJoCo, whose message says so.
"""

from __future__ import annotations

import os
import re
import stat
import struct
import xml.etree.ElementTree as ET
from pathlib import Path

from .._validation import check_allocation
from ..exceptions import MAX_NAME_CHARS, ConfigError, shown
from ..model.validate import MAX_URDF_BYTES

#: The most ``<include>`` elements an MJCF (with its includes) may hold.
MAX_INCLUDES = 1000
#: How many copies of an asset MuJoCo holds while it compiles (spec, compiler, model).
ASSET_COPIES = 3
# The attributes that name a file, by element (a texture's cube faces too).
_FILE_ATTRIBUTES = {
    "include": ("file",),
    "mesh": ("file",),
    "skin": ("file",),
    "hfield": ("file",),
    "model": ("file",),
    "texture": ("file", "fileright", "fileleft", "fileup", "filedown", "filefront", "fileback"),
}
# The folder each kind's files are under (the <compiler> attribute), else assetdir.
_DIRS = {"mesh": "meshdir", "skin": "meshdir", "hfield": "meshdir", "texture": "texturedir"}
_SIZES = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40, "": 1}


def _refuse(path: str, reason: str) -> ConfigError:
    return ConfigError("mujoco_model", path, reason)


def _regular(top: str, file: Path, what: str) -> int | None:
    """The size of ``file`` [bytes] if it is a regular file, None if it does not exist;
    anything else (a FIFO that would block MuJoCo, a device, a folder) refused."""
    try:
        st = os.stat(file)
    except OSError:
        return None  # MuJoCo says it is missing
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "not a regular file"
        raise _refuse(top, f"names {what} {shown(str(file))}, which is {kind}: give a file")
    return st.st_size


def _png_pixels(file: Path) -> int | None:
    """A PNG's width x height from its IHDR chunk (its first 24 bytes), else None."""
    try:
        with open(file, "rb") as f:
            head = f.read(24)
    except OSError:
        return None
    if len(head) == 24 and head[:8] == b"\x89PNG\r\n\x1a\n" and head[12:16] == b"IHDR":
        width, height = struct.unpack(">II", head[16:24])
        return width * height
    return None


def _hfield_samples(file: Path) -> int | None:
    """A height field file's samples: a PNG's pixels, or MuJoCo's binary format's
    declared ``nrow x ncol`` (two int32 first)."""
    if file.suffix.lower() == ".png":
        return _png_pixels(file)
    try:
        with open(file, "rb") as f:
            head = f.read(8)
    except OSError:
        return None
    if len(head) == 8:
        nrow, ncol = struct.unpack("<ii", head)
        return max(nrow, 0) * max(ncol, 0)
    return None


def _int(element: ET.Element, name: str, default: int = 0) -> int:
    try:
        return max(int(float(element.get(name, default))), 0)
    except (ValueError, OverflowError):
        return 0  # MuJoCo refuses it in its own words


def _memory(text: str) -> int:
    """``<size memory="...">``: a number of bytes with an optional K, M, G, T."""
    match = re.fullmatch(r"\s*([0-9]+)\s*([KMGT]?)\s*", text or "", re.IGNORECASE)
    return int(match[1]) * _SIZES[match[2].upper()] if match else 0


def check_mjcf_files(path: str | os.PathLike) -> None:
    """Refuse the MJCF at ``path`` if a file it or its includes name is not a regular
    file, a name is too long, or its assets exceed the memory budget (see the module's
    docstring), before MuJoCo opens any of it."""
    top = os.fspath(path)
    root_dir = Path(top).parent
    dirs: dict[str, Path] = {}
    pending, seen = [Path(top)], 0
    need = 0.0  # [bytes] the assets, once
    while pending:
        file = pending.pop()
        size = _regular(top, file, "the include")
        if size is None:
            continue
        if size > MAX_URDF_BYTES:
            raise _refuse(
                top,
                f"includes {shown(str(file))} of {size / 2**20:.0f} MiB, more than the "
                f"{MAX_URDF_BYTES >> 20} MiB a robot model may have here",
            )
        try:
            elements = list(ET.parse(file).getroot().iter())
        except (ET.ParseError, OSError):
            continue  # MuJoCo's parser says what is wrong with it
        for element in elements:
            if element.tag == "compiler":
                for key in ("meshdir", "texturedir", "assetdir"):
                    if element.get(key):
                        dirs[key] = root_dir / element.get(key)
        for element in elements:
            name = element.get("name")
            if name is not None and len(name) > MAX_NAME_CHARS:
                raise _refuse(
                    top,
                    f"has a <{element.tag}> named {shown(name)}, longer than the "
                    f"{MAX_NAME_CHARS} characters a name may have",
                )
            tag = element.tag
            if tag == "size":
                need += _memory(element.get("memory", ""))
            if tag == "hfield":
                need += 4.0 * _int(element, "nrow") * _int(element, "ncol")  # float32
            if tag == "texture" and element.get("builtin") not in (None, "none"):
                faces = 6 if element.get("type") == "cube" else 1
                need += 3.0 * faces * _int(element, "width") * _int(element, "height")
            for attribute in _FILE_ATTRIBUTES.get(tag, ()):
                named = element.get(attribute)
                if not named:
                    continue
                if tag == "include":
                    seen += 1
                    if seen > MAX_INCLUDES:
                        raise _refuse(top, f"has more than {MAX_INCLUDES} <include> elements")
                    pending.append(root_dir / named)
                    continue
                base = dirs.get(_DIRS.get(tag, "assetdir"), dirs.get("assetdir", root_dir))
                asset = base / named
                nbytes = _regular(top, asset, f"the {tag} file")
                if nbytes is None:
                    continue
                if tag == "hfield":
                    samples = _hfield_samples(asset)
                    need += 4.0 * (samples if samples is not None else nbytes)
                elif tag == "texture":
                    pixels = _png_pixels(asset)
                    need += 4.0 * pixels if pixels is not None else nbytes
                else:
                    need += nbytes
    check_allocation(
        f"the assets of the MJCF {shown(top)} ({ASSET_COPIES} copies while MuJoCo compiles)",
        need * ASSET_COPIES,
        "make its height fields, textures and meshes smaller, or leave them out (the "
        "plant drops geoms and contacts)",
    )
