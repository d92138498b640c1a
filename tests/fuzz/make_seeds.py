#!/usr/bin/python3
"""Writes the seed corpora of the fuzz targets into corpus/<target>/.

Run with Debian's python3 (standard library only): /usr/bin/python3
tests/fuzz/make_seeds.py. It writes every seed it knows and leaves other files
(reproducers of findings, added by hand) alone. Seeds are small valid files of
each format plus edge cases: empty, truncated, counts larger than the file.
The TIFF files are written byte by byte here (no libtiff), so every layout is
under control: byte orders, strips, tiles, pages, sample types, BigTIFF.
"""

import gzip
import json
import struct
import sys
import zlib
from pathlib import Path

CORPUS = Path(__file__).resolve().parent / "corpus"


def put(target, name, data):
    folder = CORPUS / target
    folder.mkdir(parents=True, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    (folder / name).write_bytes(data)


# ---------------------------------------------------------------- TIFF

SHORT, LONG, RATIONAL, ASCII, LONG8 = 3, 4, 5, 2, 16
TYPE_SIZE = {1: 1, ASCII: 1, SHORT: 2, LONG: 4, RATIONAL: 8, 16: 8}


def packbits(data):
    """PackBits with literal runs only (valid, if not small)."""
    out = bytearray()
    for i in range(0, len(data), 128):
        chunk = data[i:i + 128]
        out.append(len(chunk) - 1)
        out += chunk
    return bytes(out)


def pixels(width, height, bits, fmt, page, sample=0, samples=1):
    """Row-major samples of one page, interleaved when samples > 1."""
    out = bytearray()
    for y in range(height):
        for x in range(width):
            for s in range(samples):
                v = (x + 2 * y + 7 * page + 31 * (s + sample)) % 200
                if bits == 8:
                    out += struct.pack("<B" if fmt == 1 else "<b", v if fmt == 1 else v - 100)
                elif bits == 16:
                    out += struct.pack("<H" if fmt == 1 else "<h",
                                       v * 300 if fmt == 1 else v * 100 - 10000)
                else:
                    out += struct.pack("<f", v * 0.25)
    return bytes(out)


def swap_samples(data, bits, big):
    """Little-endian samples as the file's byte order."""
    if not big or bits == 8:
        return data
    size = bits // 8
    return b"".join(data[i:i + size][::-1] for i in range(0, len(data), size))


def tiff(pages, big=False, bigtiff=False, description=None, width=8, height=6, bits=8,
         fmt=1, samples=1, planar=1, rows_per_strip=None, tile=None, compression=1,
         resolution=None, resolution_unit=2):
    """A TIFF file of `pages` pages: strips (rows_per_strip) or tiles (tile)."""
    e = ">" if big else "<"
    header_size = 16 if bigtiff else 8
    body = bytearray()
    # Pixel data first, then the IFDs, so every offset is known when written.
    layouts = []
    for page in range(pages):
        planes = samples if planar == 2 else 1
        per_plane = 1 if planar == 2 else samples
        chunks = []
        for plane in range(planes):
            raw = pixels(width, height, bits, fmt, page, plane, per_plane)
            row = width * per_plane * bits // 8
            if tile:
                tw, th = tile
                for ty in range(0, height, th):
                    for tx in range(0, width, tw):
                        block = bytearray()
                        for y in range(ty, ty + th):
                            for x in range(tx, tx + tw):
                                px = per_plane * bits // 8
                                if y < height and x < width:
                                    block += raw[y * row + x * px:y * row + (x + 1) * px]
                                else:
                                    block += bytes(px)
                        chunks.append(bytes(block))
            else:
                rps = rows_per_strip or height
                for y in range(0, height, rps):
                    chunks.append(raw[y * row:min(height, y + rps) * row])
        stored = []
        for chunk in chunks:
            chunk = swap_samples(chunk, bits, big)
            if compression == 32773:
                chunk = packbits(chunk)
            elif compression == 8:
                chunk = zlib.compress(chunk, 9)
            stored.append((header_size + len(body), len(chunk)))
            body += chunk
            if len(body) % 2:
                body += b"\0"
        layouts.append(stored)
    text = description.encode() + b"\0" if description is not None else None

    def entries(page, ifd_at):
        stored = layouts[page]
        offsets = [o for o, _ in stored]
        counts = [c for _, c in stored]
        tags = [(256, LONG, [width]), (257, LONG, [height]),
                (258, SHORT, [bits] * samples), (259, SHORT, [compression]),
                (262, SHORT, [2 if samples == 3 else 1]),
                (277, SHORT, [samples]), (284, SHORT, [planar]),
                (339, SHORT, [fmt] * samples)]
        if tile:
            tags += [(322, LONG, [tile[0]]), (323, LONG, [tile[1]]),
                     (324, LONG, offsets), (325, LONG, counts)]
        else:
            tags += [(273, LONG, offsets), (278, LONG, [rows_per_strip or height]),
                     (279, LONG, counts)]
        if resolution:
            tags += [(282, RATIONAL, [resolution]), (283, RATIONAL, [resolution]),
                     (296, SHORT, [resolution_unit])]
        if text is not None and page == 0:
            tags.append((270, ASCII, text))
        return sorted(tags)

    def value_bytes(kind, values):
        if kind == ASCII:
            return bytes(values)
        if kind == RATIONAL:
            return b"".join(struct.pack(e + "II", int(v * 1000), 1000) for v in values)
        code = {SHORT: "H", LONG: "I", 16: "Q"}[kind]
        return b"".join(struct.pack(e + code, v) for v in values)

    ifds = bytearray()
    ifd_offsets = []
    base = header_size + len(body)
    inline = 8 if bigtiff else 4
    for page in range(pages):
        tags = entries(page, 0)
        entry_size = 20 if bigtiff else 12
        count_size = 8 if bigtiff else 2
        next_size = 8 if bigtiff else 4
        start = base + len(ifds)
        ifd_offsets.append(start)
        extra_at = start + count_size + entry_size * len(tags) + next_size
        extra = bytearray()
        ifd = bytearray(struct.pack(e + ("Q" if bigtiff else "H"), len(tags)))
        for tag, kind, values in tags:
            data = value_bytes(kind, values)
            count = len(values) if kind != ASCII else len(values)
            if len(data) <= inline:
                field = data + bytes(inline - len(data))
            else:
                field = struct.pack(e + ("Q" if bigtiff else "I"), extra_at + len(extra))
                extra += data
                if len(extra) % 2:
                    extra += b"\0"
            ifd += struct.pack(e + ("HHQ" if bigtiff else "HHI"), tag, kind, count) + field
        ifd += bytes(next_size)  # patched below
        ifds += ifd + extra
    # Chain the pages.
    for page in range(pages - 1):
        tags = len(entries(page, 0))
        at = ifd_offsets[page] - base + (8 if bigtiff else 2) + (20 if bigtiff else 12) * tags
        ifds[at:at + (8 if bigtiff else 4)] = struct.pack(e + ("Q" if bigtiff else "I"),
                                                         ifd_offsets[page + 1])
    magic = b"MM" if big else b"II"
    if bigtiff:
        header = magic + struct.pack(e + "HHHQ", 43, 8, 0, ifd_offsets[0])
    else:
        header = magic + struct.pack(e + "HI", 42, ifd_offsets[0])
    return header + bytes(body) + bytes(ifds)


def ome(size_z, size_c, kind="uint8", order="XYZCT", names=("dna", "tubulin"),
        tiffdata="<TiffData/>"):
    channels = "".join('<Channel ID="Channel:0:%d" Name="%s" SamplesPerPixel="1"/>' % (c, names[c])
                       for c in range(size_c))
    return ('<?xml version="1.0" encoding="UTF-8"?>'
            '<OME xmlns="http://www.openmicroscopy.org/Schemas/OME/2016-06">'
            '<Image ID="Image:0" Name="cell"><Pixels ID="Pixels:0" DimensionOrder="%s" '
            'Type="%s" SizeX="4" SizeY="4" SizeZ="%d" SizeC="%d" SizeT="1" '
            'PhysicalSizeX="0.1" PhysicalSizeY="0.1" PhysicalSizeZ="0.3" '
            'PhysicalSizeXUnit="&#181;m" PhysicalSizeZUnit="nm">%s%s'
            '</Pixels></Image></OME>' % (order, kind, size_z, size_c, channels, tiffdata))


def tiff_seeds():
    put("tiff", "u8-strips.tif", tiff(1, rows_per_strip=2))
    put("tiff", "u16-strips-be.tif", tiff(2, big=True, bits=16, rows_per_strip=4))
    put("tiff", "u8-tiles.tif", tiff(1, width=20, height=18, tile=(16, 16)))
    put("tiff", "u16-tiles-2pages-be.tif", tiff(2, big=True, bits=16, width=16, height=16,
                                                tile=(16, 16)))
    put("tiff", "u8-4pages-cm.tif", tiff(4, width=4, height=4, resolution=25.0,
                                         resolution_unit=3))
    put("tiff", "int8.tif", tiff(2, width=4, height=4, fmt=2))
    put("tiff", "int16-be.tif", tiff(2, big=True, width=4, height=4, bits=16, fmt=2))
    put("tiff", "float32.tif", tiff(2, width=4, height=4, bits=32, fmt=3))
    put("tiff", "rgb-contig.tif", tiff(1, width=4, height=4, samples=3))
    put("tiff", "rgb-planar.tif", tiff(1, width=4, height=4, samples=3, planar=2,
                                       rows_per_strip=2))
    put("tiff", "packbits.tif", tiff(2, width=8, height=4, compression=32773))
    put("tiff", "deflate.tif", tiff(2, width=8, height=8, bits=16, compression=8))
    put("tiff", "bigtiff.tif", tiff(2, bigtiff=True, width=4, height=4))
    put("tiff", "ome-2c2z.ome.tif", tiff(4, width=4, height=4, description=ome(2, 2)))
    put("tiff", "ome-u16-xyczt.ome.tif", tiff(4, width=4, height=4, bits=16,
                                              description=ome(2, 2, "uint16", "XYCZT")))
    put("tiff", "ome-tiffdata-ifd.ome.tif",
        tiff(3, width=4, height=4, description=ome(1, 2, tiffdata=(
            '<TiffData IFD="1" FirstC="0" PlaneCount="1"/>'
            '<TiffData IFD="0" FirstC="1" PlaneCount="1"/>'))))
    put("tiff", "ome-bad-xml.ome.tif", tiff(1, width=4, height=4,
                                            description='<?xml version="1.0"?><OME><Image>'))
    put("tiff", "imagej-hyperstack.tif", tiff(4, width=4, height=4, bits=16, resolution=4.0,
                                              description=("ImageJ=1.54f\nimages=4\n"
                                                           "channels=2\nslices=2\n"
                                                           "hyperstack=true\nunit=micron\n"
                                                           "spacing=0.5\nloop=false\n")))
    put("tiff", "imagej-stack.tif", tiff(3, width=4, height=4,
                                         description="ImageJ=1.48s\nimages=3\nslices=3\n"))
    # Edge cases.
    good = tiff(2, rows_per_strip=2)
    put("tiff", "empty.tif", b"")
    put("tiff", "header-only.tif", b"II*\0\x08\0\0\0")
    put("tiff", "truncated.tif", good[:len(good) // 2])
    put("tiff", "truncated-ifd.tif", good[:-10])
    # An IFD whose next-IFD offset points back at itself: a loop.
    loop = bytearray(tiff(1, width=4, height=4))
    first = struct.unpack("<I", loop[4:8])[0]
    entries = struct.unpack("<H", loop[first:first + 2])[0]
    at = first + 2 + 12 * entries
    loop[at:at + 4] = struct.pack("<I", first)
    put("tiff", "ifd-loop.tif", bytes(loop))
    # Width and height far beyond the bytes of the file.
    huge = bytearray(tiff(1, width=4, height=4))
    for tag_at in range(first + 2, first + 2 + 12 * entries, 12):
        tag = struct.unpack("<H", huge[tag_at:tag_at + 2])[0]
        if tag in (256, 257):
            huge[tag_at + 8:tag_at + 12] = struct.pack("<I", 0xFFFFFFF0)
    put("tiff", "huge-dims.tif", bytes(huge))
    # An entry count larger than the file.
    many = bytearray(tiff(1, width=4, height=4))
    many[first:first + 2] = struct.pack("<H", 0xFFFF)
    put("tiff", "huge-entry-count.tif", bytes(many))


# ---------------------------------------------------------------- meshes

CUBE_V = [(x, y, z) for x in (0, 1) for y in (0, 1) for z in (0, 1)]
CUBE_QUADS = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def obj_seeds():
    vs = "".join("v %g %g %g\n" % v for v in CUBE_V)
    put("obj", "cube-quads.obj", "# cube\no cube\n" + vs +
        "".join("f %d %d %d %d\n" % tuple(i + 1 for i in q) for q in CUBE_QUADS))
    put("obj", "tetra-normals.obj",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nvn 0 0 -1\nvn 0 -1 0\nvn -1 0 0\nvn 1 1 1\n"
        "f 1//1 3//1 2//1\nf 1//2 2//2 4//2\nf 1//3 4//3 3//3\nf 2//4 3//4 4//4\n")
    put("obj", "vt-vn-groups.obj",
        "mtllib cell.mtl\ng membrane\nusemtl red\ns 1\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\n"
        "l 1 2\np 3\n")
    put("obj", "negative-continued.obj",
        "v +1.5e0 -2 3\nv 4 5 \\\n 6\nv 7 8 9\nv 1 1 1\nf -4 -3 -2\nf 1/1 2/2 \\\n 4/3\nvt 0 0\n")
    put("obj", "pentagon-mixed-normals.obj",
        "v 0 0 0\nv 2 0 0\nv 3 1 0\nv 1 2 0\nv -1 1 0\nvn 0 0 1\nf 1 2 3 4 5\n"
        "f 1//1 2//1 3//1\n")
    put("obj", "empty.obj", "")
    put("obj", "only-vertices.obj", "v 1 2 3\nv 4 5 6\n")
    put("obj", "index-out-of-range.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    put("obj", "bad-numbers.obj", "v 1e39 nan inf\nv 0x10 1,5 --2\nf 0 1 2\n")
    put("obj", "unknown-statement.obj", "v 0 0 0\nbogus 1 2 3\n")


def ply_header(fmt, nv, nf, vertex_props, face_list="uchar int vertex_indices", extra=""):
    props = "".join("property %s %s\n" % p for p in vertex_props)
    return ("ply\nformat %s 1.0\ncomment fuzz seed\nobj_info tiny\nelement vertex %d\n%s"
            "element face %d\nproperty list %s\n%send_header\n"
            % (fmt, nv, props, nf, face_list, extra))


def ply_seeds():
    xyz = [("float", "x"), ("float", "y"), ("float", "z")]
    normals = xyz + [("float", "nx"), ("float", "ny"), ("float", "nz")]
    tris = [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)]
    tv = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
    put("ply", "cube-ascii.ply", ply_header("ascii", 8, 6, xyz) +
        "".join("%g %g %g\n" % v for v in CUBE_V) +
        "".join("4 %d %d %d %d\n" % q for q in CUBE_QUADS))
    put("ply", "tetra-normals-ascii.ply", ply_header("ascii", 4, 4, normals) +
        "".join("%g %g %g 0 0 1\n" % v for v in tv) +
        "".join("3 %d %d %d\n" % t for t in tris))
    for name, e, fmt in (("le", "<", "binary_little_endian"), ("be", ">", "binary_big_endian")):
        body = b"".join(struct.pack(e + "fff", *v) for v in tv)
        body += b"".join(struct.pack(e + "B3i", 3, *t) for t in tris)
        put("ply", "tetra-binary-%s.ply" % name, ply_header(fmt, 4, 4, xyz).encode() + body)
    # Doubles, an extra vertex property, vertex_index, uint lists and an extra element.
    props = [("double", "x"), ("uchar", "red"), ("double", "y"), ("double", "z"),
             ("short", "confidence")]
    body = b"".join(struct.pack("<dBddh", v[0], 200, v[1], v[2], -1) for v in tv)
    body += b"".join(struct.pack("<HIII", 3, *t) for t in tris)
    body += struct.pack("<ii", 0, 1)
    put("ply", "doubles-extra-element.ply",
        ply_header("binary_little_endian", 4, 4, props, "ushort uint vertex_index",
                   "element edge 1\nproperty int vertex1\nproperty int vertex2\n").encode()
        + body)
    put("ply", "empty.ply", "")
    put("ply", "header-only.ply", ply_header("ascii", 0, 0, xyz))
    put("ply", "huge-count.ply", ply_header("binary_little_endian", 4294967295, 1, xyz) + "abc")
    full = ply_header("binary_little_endian", 4, 4, xyz).encode() + b"".join(
        struct.pack("<fff", *v) for v in tv) + b"".join(struct.pack("<B3i", 3, *t) for t in tris)
    put("ply", "truncated-binary.ply", full[:-7])
    put("ply", "index-out-of-range.ply", ply_header("ascii", 3, 1, xyz) +
        "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n")
    put("ply", "no-end-header.ply", "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n")


# ---------------------------------------------------------------- VTK

def vtk_ascii(version, body):
    return "# vtk DataFile Version %s\nfuzz seed\nASCII\nDATASET POLYDATA\n%s" % (version, body)


def vtk_seeds():
    cube_points = "POINTS 8 float\n" + "".join("%g %g %g\n" % v for v in CUBE_V)
    put("vtk", "cube-polygons-normals.vtk", vtk_ascii("3.0", cube_points +
        "POLYGONS 6 30\n" + "".join("4 %d %d %d %d\n" % q for q in CUBE_QUADS) +
        "POINT_DATA 8\nNORMALS normals float\n" + "0 0 1\n" * 8))
    put("vtk", "strips.vtk", vtk_ascii("2.0", "POINTS 5 double\n0 0 0 1 0 0 0 1 0 1 1 0 0 2 0\n"
                                              "TRIANGLE_STRIPS 1 6\n5 0 1 2 3 4\n"))
    lines = ("POINTS 5 float\n0 0 0\n1 0 0\n2 0 0\n0 1 0\n0 2 0\n"
             "LINES 2 7\n3 0 1 2\n2 3 4\n")
    put("vtk", "lines-radius-ids.vtk", vtk_ascii("4.2", lines +
        "CELL_DATA 2\nSCALARS fibre_id unsigned_int 1\nLOOKUP_TABLE default\n7\n9\n"
        "POINT_DATA 5\nSCALARS radius float 1\nLOOKUP_TABLE default\n0.1 0.2 0.3 0.4 0.5\n"))
    put("vtk", "lines-diameter-field.vtk", vtk_ascii("4.2", lines +
        "POINT_DATA 5\nFIELD FieldData 2\ndiameter 1 5 float\n1 1 1 1 1\n"
        "labels 2 5 int\n1 2 3 4 5 6 7 8 9 10\n"))
    put("vtk", "vertices-lines-celldata.vtk", vtk_ascii("3.0", lines.replace(
        "LINES", "VERTICES 1 2\n1 0\nLINES") +
        "CELL_DATA 3\nSCALARS fibre_id int 1\nLOOKUP_TABLE default\n0 1 2\n"
        "VECTORS dir float\n1 0 0\n0 1 0\n0 0 1\n"))
    put("vtk", "v51-offsets.vtk", vtk_ascii("5.1",
        "POINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\n"
        "POLYGONS 3 6\nOFFSETS vtktypeint64\n0 3 6\nCONNECTIVITY vtktypeint64\n0 1 2 0 2 3\n"
        "LINES 2 2\nOFFSETS vtktypeint32\n0 2\nCONNECTIVITY vtktypeint32\n1 3\n"))
    # Binary (big-endian) surface and lines.
    be = struct.pack(">12f", *(c for v in [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)] for c in v))
    polys = struct.pack(">8i", 3, 0, 1, 2, 3, 0, 2, 3)
    put("vtk", "binary-polygons.vtk",
        b"# vtk DataFile Version 3.0\nbinary seed\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n"
        + be + b"\nPOLYGONS 2 8\n" + polys + b"\n")
    line_cells = struct.pack(">7i", 3, 0, 1, 2, 2, 2, 3)
    radii = struct.pack(">4f", 0.5, 0.5, 0.25, 0.25)
    ids = struct.pack(">2I", 4, 5)
    put("vtk", "binary-lines.vtk",
        b"# vtk DataFile Version 3.0\nMarion centre-lines\nBINARY\nDATASET POLYDATA\n"
        b"POINTS 4 float\n" + be + b"\nLINES 2 7\n" + line_cells +
        b"\nCELL_DATA 2\nSCALARS fibre_id unsigned_int 1\nLOOKUP_TABLE default\n" + ids +
        b"\nPOINT_DATA 4\nSCALARS radius float 1\nLOOKUP_TABLE default\n" + radii + b"\n")
    put("vtk", "empty.vtk", "")
    put("vtk", "header-only.vtk", vtk_ascii("3.0", ""))
    put("vtk", "huge-points.vtk", vtk_ascii("3.0", "POINTS 4294967295 float\n0 0 0\n"))
    put("vtk", "huge-cells.vtk", vtk_ascii("3.0", "POINTS 1 float\n0 0 0\n"
                                                  "LINES 2147483647 2147483647\n1 0\n"))
    put("vtk", "index-out-of-range.vtk", vtk_ascii("3.0", "POINTS 2 float\n0 0 0 1 1 1\n"
                                                          "LINES 1 3\n2 0 5\n"))
    put("vtk", "truncated-binary.vtk",
        b"# vtk DataFile Version 3.0\nbinary seed\nBINARY\nDATASET POLYDATA\nPOINTS 4 float\n"
        + be[:20])
    put("vtk", "unstructured.vtk", "# vtk DataFile Version 3.0\nx\nASCII\n"
                                   "DATASET UNSTRUCTURED_GRID\nPOINTS 0 float\n")


# ---------------------------------------------------------------- SWC and text

def swc_seeds():
    put("swc", "neuron.swc",
        "# ORIGINAL_SOURCE fuzz\n# id type x y z radius parent\n"
        "1 1 0 0 0 5 -1\n2 3 0 10 0 1 1\n3 3 0 20 0 0.8 2\n4 3 5 25 0 0.5 3\n"
        "5 3 -5 25 0 0.5 3\n6 2 0 -10 0 1.2 1\n7 2 0 -20 0 1 6\n")
    put("swc", "unordered-two-roots.swc",
        "3 2 1 1 1 0.5 2\n2 2 1 0 1 0.5 1\n1 1 0 0 0 2 -1\n10 1 9 9 9 1 -1\n11 3 9 9 10 1 10\n")
    put("swc", "single-node.swc", "1 1 0 0 0 1 -1\n")
    put("swc", "points.txt-like.swc", "# x y z radius\n0 0 0 0.1\n1 0 0 0.1\n\n5 5 5 0.2\n"
                                      "6 5 5 0.2\n")
    put("swc", "polyline.txt-like.swc", "0 0 0\n1 0 0\n2 1 0\n\n# second\n0 5 0\n0 6 0\n")
    put("swc", "empty.swc", "")
    put("swc", "missing-parent.swc", "1 1 0 0 0 1 -1\n2 3 1 0 0 1 7\n")
    put("swc", "duplicate-id.swc", "1 1 0 0 0 1 -1\n1 3 1 0 0 1 -1\n")
    put("swc", "cycle.swc", "1 3 0 0 0 1 2\n2 3 1 0 0 1 1\n")
    put("swc", "bad-numbers.swc", "1 1 nan 0 0 1 -1\n2 3 1e99 0 0 -1 1\n3 3 0 0 0 1 99999999999\n")


# ---------------------------------------------------------------- manifest

def manifest_seeds():
    full = {
        "$schema": "../docs/manifest.schema.json",
        "name": "HeLa cell",
        "description": "fuzz seed",
        "voxel_size_um": [0.1, 0.1, 0.3],
        "layers": [
            {"name": "membrane", "kind": "surface",
             "source": {"volume": "cell.ome.tif", "channel": 0},
             "process": {"threshold": 120, "smoothing_um": 0.2, "iso_value": 0.5,
                         "resample_um": 0.2, "min_component_um3": 1.0, "keep_largest": True,
                         "surface_smoothing_iterations": 10, "target_triangles": 20000}},
            {"name": "mitochondria", "kind": "fibres",
             "source": {"fibres": "mito.vtk", "units": "voxel"},
             "process": {"min_spur_um": 0.2, "upsample_um": 0.05, "fibre_smoothing_um": 0.1,
                         "min_length_um": 0.5}},
            {"name": "nucleus", "kind": "volume", "source": {"slices": "/data/nucleus/",
                                                             "channel": 1}},
            {"name": "er", "kind": "surface", "source": {"mesh": "er.ply"}},
        ],
    }
    put("manifest", "full.json", json.dumps(full, indent=1))
    put("manifest", "minimal.json", '{"name":"c","layers":[{"name":"m","kind":"surface",'
                                    '"source":{"mesh":"m.obj"}}]}')
    put("manifest", "fibres-um.json", json.dumps({"name": "n", "voxel_size_um": [1, 1, 1], "layers": [
        {"name": "axon", "kind": "fibres", "source": {"fibres": "n.swc", "units": "um"}}]}))
    put("manifest", "empty.json", "")
    put("manifest", "not-object.json", "[1, 2, 3]")
    put("manifest", "unknown-key.json", '{"name":"c","layers":[],"colour":1}')
    put("manifest", "bad-layer.json", '{"name":"c","layers":[{"name":"1bad","kind":"volume",'
                                      '"source":{"volume":"v.tif","channel":-1}}]}')
    put("manifest", "huge-numbers.json", '{"name":"c","voxel_size_um":[1e308,1e-320,1],'
                                         '"layers":[{"name":"a","kind":"surface","source":'
                                         '{"mesh":"a.obj"},"process":{"target_triangles":'
                                         '18446744073709551615}}]}')
    put("manifest", "deep.json", "[" * 200 + "]" * 200)


# ---------------------------------------------------------------- requests

def request_seeds():
    seeds = {
        "hello.json": {"type": "hello"},
        "render-minimal.json": {"type": "render", "id": 7, "width": 64, "height": 32},
        "render-full.json": {
            "type": "render", "id": 9007199254740991, "width": 1280, "height": 720,
            "quality": 70, "preset": "low",
            "camera": {"eye": [1, 2, 3], "target": [0, 0, 0], "up": [0, 1, 0], "fov_deg": 30},
            "params": {"mitochondria.visible": False, "membrane.opacity": 0.5,
                       "membrane.colour": "#ff8000", "mitochondria.colour": [0, 0.5, 1],
                       "effects.ao_samples": 32, "nucleus.step_um": 0.1,
                       "effects.background": "0.1,0.2,0.3"}},
        "render-view.json": {"type": "render", "id": 1, "width": 8, "height": 8, "view": "overview"},
        "render-story.json": {"type": "render", "id": 2, "width": 8, "height": 8,
                              "story": "tour", "t": 1.5},
        "tour-start.json": {"type": "tour", "action": "start"},
        "tour-join.json": {"type": "tour", "action": "join", "tour": "abc123"},
        "tour-leave.json": {"type": "tour", "action": "leave"},
    }
    for name, message in seeds.items():
        put("request", name, json.dumps(message, separators=(",", ":")))
    put("request", "empty.json", "")
    put("request", "bad-json.json", '{"type":"render",')
    put("request", "deep.json", '{"a":' * 40 + "1" + "}" * 40)
    put("request", "huge-numbers.json", '{"type":"render","id":1e300,"width":1e999,'
                                        '"height":-9223372036854775809,"quality":1.5}')
    put("request", "bad-camera.json", '{"type":"render","id":3,"width":8,"height":8,"camera":'
                                      '{"eye":[0,0,0],"target":[0,0,0],"up":[0,0,0],'
                                      '"fov_deg":400}}')
    put("request", "unknown-param.json", '{"type":"render","id":3,"width":8,"height":8,'
                                         '"params":{"membrane.opacityy":2,"x":"#zzzzzz"}}')
    put("request", "bad-utf8.json", b'{"type":"\xff\xfe"}')


# ---------------------------------------------------------------- Zarr

# FuzzZarr.cpp's images, by the input's first byte: the v2 chunks of 2 x 3 x
# 9 x 10 images (one 3 x 9 x 10 chunk per channel) through each compressor,
# the v3 shards (18 inner chunks of 1 x 2 x 4 x 4), then the metadata files.
ZARR_V2 = [(0, "none", 1), (1, "blosc", 2), (2, "zstd", 2), (3, "zlib", 4), (4, "gzip", 8)]
ZARR_CHUNK = 3 * 9 * 10
ZARR_INNER = 2 * 4 * 4
ZARR_SHARD_ENTRIES = 18


def crc32c(data):
    crc = 0xFFFFFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x82F63B78 if crc & 1 else crc >> 1
    return crc ^ 0xFFFFFFFF


def blosc_memcpyed(data, typesize):
    """A c-blosc 1 buffer stored uncompressed (flags: memcpyed)."""
    return struct.pack("<BBBBIII", 2, 1, 0x02, typesize, len(data), len(data),
                       len(data) + 16) + data


def zstd_raw(data):
    """A zstd frame of one raw block: single segment, 4-byte content size."""
    block = 1 | (len(data) << 3)
    return (struct.pack("<IB", 0xFD2FB528, 0xA0) + struct.pack("<I", len(data)) +
            struct.pack("<I", block)[:3] + data)


def zarr_seeds():
    pattern = bytes((i * 7) % 251 for i in range(8 * ZARR_CHUNK))
    for selector, compressor, size in ZARR_V2:
        data = pattern[:ZARR_CHUNK * size]
        encoded = {"none": lambda d: d, "blosc": lambda d: blosc_memcpyed(d, 2),
                   "zstd": zstd_raw, "zlib": zlib.compress,
                   "gzip": lambda d: gzip.compress(d, mtime=0)}[compressor](data)
        put("zarr", "v2-%s.chunk" % compressor, bytes([selector]) + encoded)
        put("zarr", "v2-%s-truncated.chunk" % compressor,
            bytes([selector]) + encoded[:len(encoded) // 2])
    put("zarr", "v2-blosc-too-large.chunk", bytes([1]) + struct.pack(
        "<BBBBIII", 2, 1, 0x02, 2, 1 << 30, 1 << 30, 48) + bytes(32))

    def shard(inner_size, encode, crc, at_start, big_index=False, skip=()):
        body = bytearray()
        entries = []
        index_size = 16 * ZARR_SHARD_ENTRIES + (4 if crc else 0)
        for entry in range(ZARR_SHARD_ENTRIES):
            if entry in skip:
                entries.append((2 ** 64 - 1, 2 ** 64 - 1))
                continue
            chunk = encode(pattern[entry:entry + inner_size])
            entries.append(((index_size if at_start else 0) + len(body), len(chunk)))
            body += chunk
        index = b"".join(struct.pack(">QQ" if big_index else "<QQ", o, n) for o, n in entries)
        if crc:
            index += struct.pack("<I", crc32c(index))
        return bytes(index + body if at_start else body + index)

    put("zarr", "v3-zstd-crc.shard",
        bytes([5]) + shard(ZARR_INNER, zstd_raw, crc=True, at_start=False, skip=(3, 4)))
    put("zarr", "v3-raw-start.shard",
        bytes([6]) + shard(2 * ZARR_INNER, lambda d: d, crc=False, at_start=True, skip=(0,)))
    put("zarr", "v3-blosc-bigindex.shard",
        bytes([7]) + shard(4 * ZARR_INNER, lambda d: blosc_memcpyed(d, 4), crc=False,
                           at_start=False, big_index=True))
    put("zarr", "v3-index-outside.shard", bytes([6]) + struct.pack("<QQ", 1 << 40, 64) +
        bytes(16 * (ZARR_SHARD_ENTRIES - 1)))
    put("zarr", "v3-empty.shard", bytes([5]))

    zarray = {"zarr_format": 2, "shape": [2, 3, 9, 10], "chunks": [1, 3, 9, 10],
              "dtype": "|u1", "compressor": None, "fill_value": 5, "order": "F",
              "filters": None, "dimension_separator": "/"}
    put("zarr", "zarray.json", bytes([8]) + json.dumps(zarray).encode())
    zarray.update(shape=[2, 3, 90000, 100000], chunks=[1, 1, 4096, 4096])
    put("zarr", "zarray-huge.json", bytes([8]) + json.dumps(zarray).encode())
    zattrs = {"multiscales": [{"version": "0.4", "axes": [
        {"name": "c", "type": "channel"}, {"name": "z", "type": "space", "unit": "millimeter"},
        {"name": "y", "type": "space", "unit": "angstrom"}, {"name": "x", "type": "space"}],
        "coordinateTransformations": [{"type": "scale", "scale": [1, 2, 2, 2]}],
        "datasets": [{"path": "0", "coordinateTransformations": [
            {"type": "scale", "scale": [1, 0.001, 1, 0.5]},
            {"type": "translation", "translation": [0, 1, 1, 1]}]}]}],
        "omero": {"channels": [{"label": "a"}, {"label": 3}]}}
    put("zarr", "zattrs.json", bytes([9]) + json.dumps(zattrs).encode())
    put("zarr", "zattrs-bad.json", bytes([9]) + b'{"multiscales": [{"axes": ["x", "y"]}]}')
    array = {"zarr_format": 3, "node_type": "array", "shape": [2, 3, 9, 10],
             "data_type": "int16", "chunk_grid": {"name": "regular",
                                                  "configuration": {"chunk_shape": [1, 3, 5, 5]}},
             "chunk_key_encoding": {"name": "v2", "configuration": {"separator": "."}},
             "fill_value": -7, "codecs": [{"name": "bytes", "configuration": {"endian": "big"}},
                                          {"name": "gzip", "configuration": {"level": 1}}]}
    put("zarr", "zarr-array.json", bytes([10]) + json.dumps(array).encode())


def main():
    tiff_seeds()
    obj_seeds()
    ply_seeds()
    vtk_seeds()
    swc_seeds()
    manifest_seeds()
    request_seeds()
    zarr_seeds()
    for folder in sorted(CORPUS.iterdir()):
        files = sorted(folder.iterdir())
        big = [f.name for f in files if f.stat().st_size > 4096]
        print("%s: %d files%s" % (folder.name, len(files), ", over 4 KiB: %s" % big if big else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
