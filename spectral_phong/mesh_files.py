"""Mesh files checked before VTK reads them: VTK's readers trust a file's header, and a truncated or
inconsistent file crashes the process instead of failing.

By extension: a PLY's header (format, elements, property types, vertices before faces), that its
data holds every element the header declares, as numbers, and that its faces' vertex indices exist;
a binary STL's size against its triangle count, an ASCII STL's facets; an OBJ's vertex and face
lines and that its faces' v, vt and vn numbers exist; a legacy VTK file's signature and version
against its cells, a VTP file's signature.
"""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np

from .schema import InputError

__all__ = ["MESH_FORMATS", "MeshError", "check_mesh_file"]

MESH_FORMATS = (".ply", ".obj", ".stl", ".vtk", ".vtp")
_SIGNATURES = ((b"ply", "a PLY file"), (b"# vtk DataFile", "a legacy VTK file"), (b"<?xml", "an XML file"),
               (b"<VTKFile", "a VTK XML file"), (b"\x89PNG", "a PNG image"), (b"\xff\xd8\xff", "a JPEG image"),
               (b"II*\x00", "a TIFF image"), (b"MM\x00*", "a TIFF image"), (b"v/1\x01", "an OpenEXR image"))
# PLY types as struct (and numpy) codes.
_PLY_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h", "ushort": "H",
              "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I", "float": "f", "float32": "f",
              "double": "d", "float64": "d"}
_PLY_ORDER = {"ascii": "", "binary_little_endian": "<", "binary_big_endian": ">"}
_PLY_INDICES = ("vertex_indices", "vertex_index")  # the face lists VTK reads
_HEADER_LIMIT = 1 << 20
_NUMBER_BYTES = b"0123456789+-.eEnaNAifIF \t\r\n"  # those of numbers, nan and inf, and the spaces between them
_NOT_A_NUMBER_BYTE = re.compile(b"[^" + re.escape(_NUMBER_BYTES) + b"]")
_SPACE = np.isin(np.arange(256), list(b" \t\r\n"))

# A PLY property: (name, count type or None for a scalar, value type); an element: (name, count, properties).
_Property = tuple[str, str | None, str]
_Element = tuple[str, int, list[_Property]]


class MeshError(InputError):
    """A mesh file that cannot be used, with the reason."""


def check_mesh_file(path: Path) -> None:
    """MeshError unless ``path`` is a file of a supported format whose contents agree with its header."""
    if not path.exists():
        raise MeshError(f"mesh {path}: file not found")
    if not path.is_file():
        raise MeshError(f"mesh {path}: {'a directory' if path.is_dir() else 'not a regular file'}, not a mesh file")
    suffix = path.suffix.lower()
    if suffix not in MESH_FORMATS:
        raise MeshError(f"mesh {path}: '{suffix or 'no extension'}' is not a mesh format; expected {', '.join(MESH_FORMATS)}")
    size = path.stat().st_size
    if size == 0:
        raise MeshError(f"mesh {path}: the file is empty (0 bytes)")
    with path.open("rb") as file:
        head = file.read(_HEADER_LIMIT)
    if suffix == ".ply":
        _check_ply(path, head)
    elif suffix == ".stl":
        _check_stl(path, head, size)
    elif suffix == ".obj":
        _check_obj(path, head)
    elif suffix == ".vtk":
        _check_legacy_vtk(path, head)
    elif suffix == ".vtp" and not head.lstrip().startswith((b"<?xml", b"<VTKFile")):
        _not_a(path, head, "a VTK XML file (one that starts with '<?xml' or '<VTKFile')")


def _check_legacy_vtk(path: Path, head: bytes) -> None:
    version = re.match(rb"# vtk DataFile Version (\d+(?:\.\d+)?)[ \t]*\r?\n", head)
    if version is None:
        _not_a(path, head, "a legacy VTK file (one that starts with a line '# vtk DataFile Version 5.1')")
    # Before version 5, cells were stored without OFFSETS; read that way, 5's cells crash VTK.
    if float(version.group(1)) < 5 and re.search(rb"\nOFFSETS\s", path.read_bytes()):
        raise MeshError(f"mesh {path}: the file says version {version.group(1).decode()} but stores its cells as version 5 "
                        "does (OFFSETS)")


def _found(head: bytes) -> str | None:
    return next((name for signature, name in _SIGNATURES if head.startswith(signature)), None)


def _not_a(path: Path, head: bytes, expected: str) -> None:
    found = _found(head)
    raise MeshError(f"mesh {path}: not {expected}" + (f"; it is {found}" if found else ""))


def _check_ply(path: Path, head: bytes) -> None:
    if not re.match(rb"ply\r?\n", head):
        _not_a(path, head, "a PLY file (one that starts with 'ply')")
    end = re.search(rb"\nend_header[ \t]*\r?\n", head)
    if end is None:
        raise MeshError(f"mesh {path}: the PLY header has no end_header line")
    order, elements = _ply_header(path, head[:end.start()].decode("ascii", errors="replace"))
    if order:
        _ply_binary(path, np.memmap(path, dtype=np.uint8, mode="r"), end.end(), order, elements)
    else:
        body = path.read_bytes()[end.end():]
        _ply_ascii_words(path, body, head[:end.end()].count(b"\n"))
        _ply_ascii(path, body, elements)


def _ply_header(path: Path, text: str) -> tuple[str, list[_Element]]:
    """The byte order ("" for ASCII) and the elements of a PLY header."""
    order, elements = None, []
    for number, line in enumerate(text.splitlines()[1:], 2):
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) == 3 and words[1] in _PLY_ORDER:
            order = _PLY_ORDER[words[1]]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append((words[1], int(words[2]), []))
        elif words[0] == "property" and elements and len(words) == 3 and words[1] in _PLY_TYPES:
            elements[-1][2].append((words[2], None, words[1]))
        elif (words[:2] == ["property", "list"] and elements and len(words) == 5 and words[3] in _PLY_TYPES
              and _PLY_TYPES.get(words[2], "f") in "bBhHiI"):
            elements[-1][2].append((words[4], words[2], words[3]))
        else:
            raise MeshError(f"mesh {path}: PLY header line {number} is no format, element or property line: {line.strip()!r}")
    if order is None:
        raise MeshError(f"mesh {path}: the PLY header has no 'format ascii|binary_little_endian|binary_big_endian 1.0' line")
    names = [e[0] for e in elements]
    if "vertex" not in names or not {"x", "y", "z"} <= {p[0] for p in elements[names.index("vertex")][2] if p[1] is None}:
        raise MeshError(f"mesh {path}: the PLY header declares no vertex element with properties x, y and z")
    # VTK's reader crashes on faces declared before the vertices, or without their list of vertex indices.
    if "face" in names and names.index("face") < names.index("vertex"):
        raise MeshError(f"mesh {path}: the PLY header declares its faces before its vertices, which VTK cannot read")
    if "face" in names and not any(p[0] in _PLY_INDICES and p[1] is not None for p in elements[names.index("face")][2]):
        raise MeshError(f"mesh {path}: the PLY header's face element has no list property vertex_indices")
    return order, elements


def _declared(elements: list[_Element], last: int) -> str:
    """'1200 vertices and 2000 faces': the counts of the elements up to ``last``."""
    names = [f"{count} {name if count == 1 else {'vertex': 'vertices', 'face': 'faces'}.get(name, name + ' elements')}"
             for name, count, _ in elements[:last + 1]]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _size(kind: str) -> int:
    return struct.calcsize("<" + _PLY_TYPES[kind])


def _ply_binary(path: Path, raw: np.ndarray, start: int, order: str, elements: list[_Element]) -> None:
    """MeshError unless the binary data after the header holds every element it declares."""
    position, listed = start, False
    for index, (name, count, properties) in enumerate(elements):
        if any(p[1] is not None for p in properties):
            position, indices = _ply_binary_lists(path, raw, position, order, count, properties)
            listed = True
        else:
            position, indices = position + count * sum(_size(p[2]) for p in properties), []
        if position > raw.size:
            raise MeshError(f"mesh {path}: binary PLY declares {_declared(elements, index)} ({'at least ' if listed else ''}"
                            f"{position - start} bytes) but only {raw.size - start} bytes follow the header")
        if name == "face":
            _check_indices(path, indices, elements)


def _ply_binary_lists(path: Path, raw: np.ndarray, position: int, order: str, count: int,
                      properties: list[_Property]) -> tuple[int, list[np.ndarray]]:
    """The end of an element with list properties (past ``raw.size`` where the data ends first) and its face
    index lists: rows whose lists are as long as the first row's are read at once, other rows one by one."""
    if count == 0:
        return position, []
    fields, end = [], position
    for number, (_, count_type, kind) in enumerate(properties):
        if count_type is None:
            fields.append((f"v{number}", order + _PLY_TYPES[kind]))
            end += _size(kind)
            continue
        if end + _size(count_type) > raw.size:
            return end + _size(count_type), []
        length = max(struct.unpack_from(order + _PLY_TYPES[count_type], raw, end)[0], 0)
        fields += [(f"n{number}", order + _PLY_TYPES[count_type]), (f"v{number}", order + _PLY_TYPES[kind], (length,))]
        end += _size(count_type) + length * _size(kind)
    if end > raw.size:
        return end, []
    row = np.dtype(fields)
    if position + count * row.itemsize <= raw.size:
        rows = np.frombuffer(raw, row, count, position)
        if all(rows[name][0] >= 0 and np.all(rows[name] == rows[name][0]) for name in row.names if name[0] == "n"):
            return position + count * row.itemsize, [rows[f"v{n}"].reshape(-1) for n, p in enumerate(properties)
                                                      if p[1] is not None and p[0] in _PLY_INDICES]
    return _ply_binary_walk(path, raw, position, order, count, properties)


def _ply_binary_walk(path: Path, raw: np.ndarray, position: int, order: str, count: int,
                     properties: list[_Property]) -> tuple[int, list[np.ndarray]]:
    layout = [(name, kind, _size(kind), None if count_type is None else struct.Struct(order + _PLY_TYPES[count_type]))
              for name, count_type, kind in properties]
    spans: dict[str, list[tuple[int, int]]] = {}  # per value type, the (byte offset, length) of each face index list
    data = memoryview(raw)
    for row in range(count):
        for name, kind, size, counter in layout:
            if counter is None:
                position += size
                continue
            if position + counter.size > raw.size:
                return position + counter.size, []
            length = counter.unpack_from(data, position)[0]
            position += counter.size
            if length < 0:
                raise MeshError(f"mesh {path}: binary PLY list {name} of row {row} has a negative length ({length})")
            if name in _PLY_INDICES:
                spans.setdefault(kind, []).append((position, length))
            position += length * size
    if position > raw.size:
        return position, []
    return position, [_gathered(raw, np.array(found).reshape(-1, 2), np.dtype(order + _PLY_TYPES[kind]))
                      for kind, found in spans.items()]


def _gathered(raw: np.ndarray, spans: np.ndarray, dtype: np.dtype) -> np.ndarray:
    """The values of the lists at ``spans`` (byte offset, length) of ``raw``, one after another."""
    offsets = _list_items(spans, dtype.itemsize)
    return np.ascontiguousarray(raw[offsets[:, None] + np.arange(dtype.itemsize)]).view(dtype).reshape(-1)


def _list_items(spans: np.ndarray, step: int) -> np.ndarray:
    """Where each item of the lists at ``spans`` (start, length) lies, items ``step`` apart."""
    starts, lengths = spans[:, 0], spans[:, 1]
    return np.repeat(starts - (np.cumsum(lengths) - lengths) * step, lengths) + np.arange(lengths.sum()) * step


def _ply_ascii_words(path: Path, body: bytes, header_lines: int) -> None:
    """MeshError unless the values are numbers (VTK reads any other word as 0)."""
    if body.translate(None, _NUMBER_BYTES):
        stray = _NOT_A_NUMBER_BYTE.search(body).start()
        start, end = body.rfind(b"\n", 0, stray) + 1, body.find(b"\n", stray)
        words = re.split(rb"[ \t\r\n]+", body[start:end if end >= 0 else len(body)])
        word = next(w for w in words if w.translate(None, _NUMBER_BYTES))
        line = header_lines + body.count(b"\n", 0, stray) + 1
        raise MeshError(f"mesh {path}: ASCII PLY line {line} has {word.decode(errors='replace')!r}, not a number")


def _ply_ascii(path: Path, body: bytes, elements: list[_Element]) -> None:
    """MeshError unless the values after the header hold every element the header declares (VTK reads them as one
    stream of words, whatever the lines)."""
    space = _SPACE[np.frombuffer(body, np.uint8)]
    starts = np.flatnonzero(~space & np.concatenate(([True], space[:-1])))  # where each value begins
    position, listed = 0, False
    for index, (name, count, properties) in enumerate(elements):
        if any(p[1] is not None for p in properties):
            position, indices = _ply_ascii_lists(path, body, starts, position, count, properties)
            listed = True
        else:
            position, indices = position + count * len(properties), []
        if position > starts.size:
            raise MeshError(f"mesh {path}: ASCII PLY declares {_declared(elements, index)} ({'at least ' if listed else ''}"
                            f"{position} values) but only {starts.size} values follow the header")
        if name == "face":
            _check_indices(path, indices, elements)


def _ply_ascii_lists(path: Path, body: bytes, starts: np.ndarray, position: int, count: int,
                     properties: list[_Property]) -> tuple[int, list[np.ndarray]]:
    """As _ply_binary_lists, for the ASCII values from the ``position``-th on: an element of one index list (a
    face's) whose rows all have the first row's length is read at once."""
    if count == 0 or position >= starts.size:
        return position + (count > 0), []
    values = _numbers(path, body[starts[position]:].rstrip())
    if len(properties) == 1 and properties[0][0] in _PLY_INDICES and values[0] >= 0 and float(values[0]).is_integer():
        width = 1 + int(values[0])
        if count * width <= values.size:
            rows = values[:count * width].reshape(count, width)
            if np.all(rows[:, 0] == rows[0, 0]):
                return position + count * width, [rows[:, 1:].reshape(-1)]
    numbers, item, spans = values.tolist(), 0, []  # spans: the (item, length) of each face index list
    for row in range(count):
        for name, count_type, _ in properties:
            if item >= len(numbers):
                return position + item + 1, []
            if count_type is None:
                item += 1
                continue
            length = numbers[item]
            if length < 0 or not float(length).is_integer():
                raise MeshError(f"mesh {path}: ASCII PLY list {name} of row {row} has the length {length}, not a count")
            if name in _PLY_INDICES:
                spans.append((item + 1, int(length)))
            item += 1 + int(length)
    if item > len(numbers):
        return position + item, []
    return position + item, [values[_list_items(np.array(spans, dtype=np.int64).reshape(-1, 2), 1)]]


def _numbers(path: Path, text: bytes) -> np.ndarray:
    """The numbers of ``text``, as integers where they all are."""
    try:
        return np.fromstring(text, dtype=np.int64, sep=" ")
    except ValueError:
        pass
    try:
        return np.fromstring(text, dtype=np.float64, sep=" ")
    except ValueError:
        word = next(w for w in text.split() if not _is_number(w))
        raise MeshError(f"mesh {path}: ASCII PLY has {word.decode(errors='replace')!r}, not a number") from None


def _is_number(word: bytes) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _check_indices(path: Path, indices: list[np.ndarray], elements: list[_Element]) -> None:
    """MeshError unless every face index names a declared vertex (VTK reads past its arrays otherwise)."""
    vertices = next(count for name, count, _ in elements if name == "vertex")
    flat = np.concatenate(indices) if indices else np.zeros(0, dtype=np.int64)
    bad = (flat < 0) | (flat >= vertices) | (flat != np.floor(flat))
    if np.any(bad):
        value = flat[np.argmax(bad)]
        raise MeshError(f"mesh {path}: a face refers to vertex {int(value) if float(value).is_integer() else value}, but the PLY declares "
                        f"{_declared([e for e in elements if e[0] == 'vertex'], 0)}")


def _check_stl(path: Path, head: bytes, size: int) -> None:
    triangles = struct.unpack_from("<I", head, 80)[0] if size >= 84 else None
    if triangles is not None and size == 84 + 50 * triangles:
        if triangles == 0:
            raise MeshError(f"mesh {path}: the binary STL has no triangles")
        return
    if head.lstrip()[:5].lower() != b"solid" or (size >= 84 and b"facet" not in head[:4096].lower()):
        if triangles is None:
            _not_a(path, head, f"an STL file: {size} bytes are fewer than a binary STL's 84-byte header, and it does not "
                               "start with 'solid'")
        raise MeshError(f"mesh {path}: binary STL declares {triangles} triangles ({84 + 50 * triangles} bytes) but the file has "
                        f"{size} bytes")
    text = path.read_bytes()
    case = str.lower if b"facet" in head[:4096] else str.upper
    facets, vertices = (text.count(case(word).encode()) for word in ("facet normal", "vertex"))
    if facets == 0:
        raise MeshError(f"mesh {path}: the ASCII STL has no facets ('facet normal' lines)")
    if vertices != 3 * facets:
        raise MeshError(f"mesh {path}: the ASCII STL has {facets} facets but {vertices} vertices, not 3 per facet")
    if b"endsolid" not in text[-1024:].lower():
        raise MeshError(f"mesh {path}: the ASCII STL has no 'endsolid' line: is it cut short?")


def _check_obj(path: Path, head: bytes) -> None:
    """MeshError unless the OBJ has v and f lines and its faces name existing v, vt and vn lines: VTK's reader checks
    none of that and writes past its arrays. (What it cannot parse, it refuses safely.)"""
    found = _found(head)
    if found:
        raise MeshError(f"mesh {path}: not an OBJ file; it is {found}")
    text = path.read_bytes().replace(b"\\\n", b" ")  # a backslash continues a line
    codes = np.frombuffer(text, np.uint8)
    starts = np.concatenate(([0], np.flatnonzero(codes == 10) + 1))
    first, second, third = (codes[np.minimum(starts + k, codes.size - 1)] for k in range(3))
    blank = (second == 32) | (second == 9), (third == 32) | (third == 9)
    kinds = {b"v": (first == 118) & blank[0], b"vt": (first == 118) & (second == 116) & blank[1],
             b"vn": (first == 118) & (second == 110) & blank[1], b"f": (first == 102) & blank[0]}
    counts = {kind: int(np.count_nonzero(lines)) for kind, lines in kinds.items()}
    indented = [text[a:b] for a, b in zip(starts[:-1], starts[1:]) if text[a:a + 1] in (b" ", b"\t")] if (
        np.any((first == 32) | (first == 9))) else []
    for line in indented:  # rare: VTK skips the blanks before a line's keyword
        words = line.split()
        if words and words[0] in counts:
            counts[words[0]] += 1
    if not counts[b"v"]:
        raise MeshError(f"mesh {path}: the OBJ has no vertex lines ('v x y z')")
    if not counts[b"f"]:
        raise MeshError(f"mesh {path}: the OBJ has no face lines ('f i j k')")
    in_face = np.repeat(kinds[b"f"], np.diff(np.concatenate((starts, [codes.size]))))
    in_face[starts[kinds[b"f"]]] = False  # the keyword
    faces = codes[in_face].tobytes() + b" ".join(line.split(None, 1)[1] for line in indented if line.split()[0] == b"f")
    for kind, top in zip((b"v", b"vt", b"vn"), _highest_references(path, faces)):
        if top > counts[kind]:
            raise MeshError(f"mesh {path}: a face refers to {kind.decode()} {top}, but the OBJ has {counts[kind]} "
                            f"'{kind.decode()}' line{'' if counts[kind] == 1 else 's'}")


def _highest_references(path: Path, faces: bytes) -> list[int]:
    """The largest v, vt and vn numbers in the references (v, v/vt, v//vn, v/vt/vn) that make up ``faces``."""
    stray = faces.translate(None, b"0123456789-/ \t\r\n")
    try:
        numbers = np.fromstring(faces.replace(b"/", b" "), dtype=np.int64, sep=" ") if not stray else None
    except ValueError:
        numbers = None
    if numbers is None:
        raise MeshError(f"mesh {path}: an f line holds more than references (v, v/vt, v//vn, v/vt/vn)"
                        + (f": {stray[:1].decode(errors='replace')!r}" if stray else ""))
    codes = np.frombuffer(faces, np.uint8)
    digit, slash = ((codes >= 48) & (codes <= 57)) | (codes == 45), codes == 47
    word = ~digit & ~slash
    word_starts = ~word & np.concatenate(([True], word[:-1]))
    number_starts = np.flatnonzero(digit & np.concatenate(([True], ~digit[:-1])))
    if number_starts.size != numbers.size or not numbers.size:
        return [0, 0, 0]
    before = np.cumsum(slash, dtype=np.int32)[number_starts]  # the slashes before each number
    field = before - np.maximum.accumulate(np.where(word_starts[number_starts], before, 0))  # ... in its word
    return [int(numbers[field == k].max(initial=0)) for k in range(3)]
