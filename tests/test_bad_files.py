"""Broken mesh and texture files: the command line names the file and what is wrong in one line, exits 2, writes nothing.

Without the checks, several of these crash the process in VTK (a truncated PLY, face indices past the vertices)
or print pages of VTK's and the image decoders' own messages first.
"""

import struct
import zlib

import imagecodecs
import numpy as np
import OpenEXR
import pytest
import pyvista

from spectral_phong.mesh import MeshError, load_mesh

from .test_cli import run_cli

_LIT_SCENE = """
[render]
width = 8
height = 8
spectral_step = 20

[[lights]]
type = "point"
position = [3, 3, 6]

[[materials]]
name = "m"
"""

MESH_SCENE = _LIT_SCENE + """
[[objects]]
type = "mesh"
path = "{name}"
material = "m"
"""

TEXTURE_SCENE = _LIT_SCENE + """diffuse = {{ texture = "{name}" }}

[[objects]]
type = "sphere"
center = [0, 0, 0]
radius = 1
material = "m"
"""

TRIANGLE_HEADER = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                   b"element face 1\nproperty list uchar int vertex_indices\nend_header\n")
TRIANGLE_VERTICES = np.array([0, 0, 0, 1, 0, 0, 0, 1, 0], "<f4").tobytes()


def sphere():
    return pyvista.Sphere(theta_resolution=8, phi_resolution=8)


def saved(path, binary=True):
    sphere().save(path, binary=binary)
    return path.read_bytes()


def png_chunk(kind, data):
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def good_png():
    return imagecodecs.png_encode(np.random.default_rng(0).integers(0, 256, (16, 16, 3), dtype=np.uint8))


def truncated_exr(path):
    plane = np.random.default_rng(0).random((32, 32)).astype(np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"T.500nm": plane, "T.600nm": plane}) as exr:
        exr.write(str(path))
    data = path.read_bytes()
    return data[:len(data) // 2]


def ply_header_length(data):
    return data.index(b"end_header\n") + len(b"end_header\n")


# name: (writes the file's bytes, or makes it a directory (None), given its path; words the error must contain)
MESHES = {
    "truncated_vertices.ply": (lambda p: (d := saved(p))[:ply_header_length(d) + 500],
                               "binary PLY declares 50 vertices (1200 bytes) but only 500 bytes follow the header"),
    "truncated_faces.ply": (lambda p: saved(p)[:-20], "binary PLY declares 50 vertices and 96 faces (at least"),
    "index_past_vertices.ply": (lambda p: TRIANGLE_HEADER + TRIANGLE_VERTICES + bytes([3]) + np.array([0, 1, 10**6], "<i4").tobytes(),
                                "a face refers to vertex 1000000, but the PLY declares 3 vertices"),
    "truncated.ascii.ply": (lambda p: (d := saved(p, binary=False))[:len(d) // 2], "ASCII PLY declares 50 vertices"),
    "not_a_number.ascii.ply": (lambda p: TRIANGLE_HEADER.replace(b"binary_little_endian", b"ascii") + b"0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n",
                               "ASCII PLY line 11 has 'x', not a number"),
    "bad_type.ply": (lambda p: TRIANGLE_HEADER.replace(b"float z", b"flaot z") + TRIANGLE_VERTICES,
                     "PLY header line 6 is no format, element or property line: 'property flaot z'"),
    "x.png": (lambda p: good_png(), "'.png' is not a mesh format; expected .ply, .obj, .stl, .vtk, .vtp"),
    "empty.stl": (lambda p: b"", "the file is empty (0 bytes)"),
    "truncated.stl": (lambda p: saved(p)[:2000], "binary STL declares 96 triangles (4884 bytes) but the file has 2000 bytes"),
    "truncated.ascii.stl": (lambda p: (d := saved(p, binary=False))[:len(d) // 2], "the ASCII STL has"),
    "points_only.obj": (lambda p: b"v 0 0 0\nv 1 0 0\nv 0 1 0\n", "the OBJ has no face lines"),
    "index_past_vertices.obj": (lambda p: b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/2\n",
                                "a face refers to vt 2, but the OBJ has 1 'vt' line"),
    "index_past_points.vtk": (lambda p: b"# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\nPOINTS 3 float\n"
                              b"0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 99999\n",
                              "a cell refers to point 99999 (counting from 0), but the mesh has 3 points"),
    "faces_first.ply": (lambda p: TRIANGLE_HEADER.replace(b"element vertex 3\nproperty float x\nproperty float y\nproperty float z\n",
                                                          b"").replace(b"end_header", b"element vertex 3\nproperty float x\n"
                                                                       b"property float y\nproperty float z\nend_header"),
                        "the PLY header declares its faces before its vertices, which VTK cannot read"),
    "truncated.vtp": (lambda p: (d := saved(p))[:len(d) // 2], "VTK failed reading it: Error parsing XML"),
    "folder.ply": (None, "a directory, not a mesh file"),
}

def jpeg_declaring(width, height):
    """A small JPEG whose frame header (SOF0) declares width × height."""
    data = bytearray(imagecodecs.jpeg8_encode(np.zeros((8, 8, 3), np.uint8)))
    frame = data.index(b"\xff\xc0")
    data[frame + 5:frame + 9] = struct.pack(">HH", height, width)
    return bytes(data)


TEXTURES = {
    "damaged.png": (lambda p: (d := good_png())[:29] + bytes([d[29] ^ 0xFF]) + d[30:], "PNG chunk IHDR at byte 8 fails its checksum"),
    "garbage.png": (lambda p: bytes(range(7, 107)), "not a PNG, JPEG or TIFF image"),
    "zero_by_zero.png": (lambda p: b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", struct.pack(">IIBBBBB", 0, 0, 8, 2, 0, 0, 0))
                         + png_chunk(b"IDAT", zlib.compress(b"")) + png_chunk(b"IEND", b""), "the PNG is 0 × 0 pixels"),
    "empty.png": (lambda p: b"", "the file is empty (0 bytes)"),
    "huge.png": (lambda p: b"\x89PNG\r\n\x1a\n" + png_chunk(b"IHDR", struct.pack(">IIBBBBB", 100000, 100000, 8, 2, 0, 0, 0))
                 + png_chunk(b"IDAT", zlib.compress(b"")) + png_chunk(b"IEND", b""),
                 "100000 × 100000 pixels, more than 67108864 (8192²)"),  # refused before 28 GiB are allocated
    "large.jpg": (lambda p: jpeg_declaring(9000, 9000), "9000 × 9000 pixels, more than 67108864 (8192²)"),
    "huge.jpg": (lambda p: jpeg_declaring(65535, 65535), "more than 67108864 (8192²) pixels"),  # PIL's bomb limit
    "truncated.png": (lambda p: (d := good_png())[:len(d) // 2], "PNG chunk IDAT at byte 33 runs past the end of the file"),
    "truncated.jpg": (lambda p: imagecodecs.jpeg8_encode(np.zeros((8, 8, 3), np.uint8))[:100], "cannot decode the JPEG image"),
    "truncated.exr": (truncated_exr, "cannot read the EXR: (EXR_ERR_"),
    "folder.png": (None, "a directory, not an image file"),
}


def run_bad(tmp_path, name, write, scene):
    path = tmp_path / name
    if write is None:
        path.mkdir()
    else:
        path.write_bytes(write(path))
    (tmp_path / "scene.toml").write_text(scene.format(name=name))
    return run_cli("render", "scene.toml", "-o", "images", cwd=tmp_path)


def assert_one_line(completed, tmp_path, key, name, words):
    lines = completed.stderr.strip().splitlines()
    assert completed.returncode == 2, (completed.returncode, completed.stderr)
    assert len(lines) == 1, completed.stderr
    assert lines[0].startswith(f"spectral-phong: error: scene.toml: {key}: ") and name in lines[0], lines[0]
    assert words in lines[0], lines[0]
    assert not (tmp_path / "images").exists()


@pytest.mark.parametrize("name", MESHES)
def test_a_bad_mesh_file_is_one_line_naming_it(tmp_path, name):
    write, words = MESHES[name]
    assert_one_line(run_bad(tmp_path, name, write, MESH_SCENE), tmp_path, "objects[0].path", name, words)


@pytest.mark.parametrize("name", TEXTURES)
def test_a_bad_texture_file_is_one_line_naming_it(tmp_path, name):
    write, words = TEXTURES[name]
    assert_one_line(run_bad(tmp_path, name, write, TEXTURE_SCENE), tmp_path, "materials[0].diffuse.texture", name, words)


@pytest.mark.parametrize("name, binary", [("s.ply", True), ("s.ply", False), ("s.stl", True), ("s.stl", False), ("s.obj", True),
                                          ("s.vtk", True), ("s.vtk", False), ("s.vtp", True), ("s.vtp", False)])
def test_the_checks_pass_every_format_pyvista_writes(tmp_path, name, binary):
    path = tmp_path / name
    sphere().save(path, **({"binary": binary} if path.suffix != ".obj" else {}))
    assert load_mesh(path, 0).triangles.shape == (96, 3)


@pytest.mark.parametrize("binary", [True, False])
def test_faces_of_mixed_lengths_are_walked(tmp_path, binary):
    quad_and_triangle = pyvista.PolyData(np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], float),
                                         faces=np.array([4, 0, 1, 2, 3, 3, 1, 4, 2]))
    path = tmp_path / "mixed.ply"
    quad_and_triangle.save(path, binary=binary)
    assert load_mesh(path, 0).triangles.shape == (3, 3)
    path.write_bytes(path.read_bytes()[:-3])
    with pytest.raises(MeshError, match="declares 5 vertices and 2 faces"):
        load_mesh(path, 0)


def test_a_face_of_no_vertices_is_left_out(tmp_path):
    path = tmp_path / "empty_face.ply"
    path.write_bytes(TRIANGLE_HEADER.replace(b"face 1", b"face 2") + TRIANGLE_VERTICES + bytes([0])
                     + bytes([3]) + np.array([0, 1, 2], "<i4").tobytes())
    np.testing.assert_array_equal(load_mesh(path, 0).triangles, [[0, 1, 2]])


def test_a_big_endian_ply_reads(tmp_path):
    path = tmp_path / "big.ply"
    path.write_bytes(TRIANGLE_HEADER.replace(b"little", b"big") + np.array([0, 0, 0, 1, 0, 0, 0, 1, 0], ">f4").tobytes()
                     + bytes([3]) + np.array([0, 1, 2], ">i4").tobytes())
    np.testing.assert_array_equal(load_mesh(path, 0, smooth=False).vertices, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])
