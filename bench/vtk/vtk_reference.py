#!/usr/bin/python3
"""VTK reference renderer for Marion's frame benchmark.

Renders one marion-data cell folder (membrane.ply, nucleus.ply, mitochondria.vtk,
microtubules.vtk) the way a scientist would with stock VTK: a translucent membrane
composited with depth peeling over an opaque nucleus, fibre centre-lines as
vtkTubeFilter tubes. It times a 360-degree turntable of the camera and writes the
figures as JSON.

Run with Debian's interpreter (/usr/bin/python3, which sees python3-vtk9) on an X11
display; run_vtk_reference.sh provides one with Xvfb and Mesa's llvmpipe.

Exit status: 0 on success, 2 for bad arguments or a missing or malformed input
file (the message names the file and where it broke), 3 when VTK cannot render
as asked (no display, wrong window size).
"""

import argparse
import json
import math
import os
import re
import sys
import time

LAYERS = ("membrane", "nucleus", "mitochondria", "microtubules")
SURFACE_FILES = {"membrane": "membrane.ply", "nucleus": "nucleus.ply"}
FIBRE_FILES = {"mitochondria": "mitochondria.vtk", "microtubules": "microtubules.vtk"}

# The colours and the opacity the issue fixes for the comparison with Marion.
MEMBRANE_RGB = (0.9, 0.55, 0.45)
MEMBRANE_OPACITY = 0.3
NUCLEUS_RGB = (0.35, 0.45, 0.85)
MITOCHONDRIA_RGB = (0.35, 0.8, 0.4)
MICROTUBULE_RGB = (0.8, 0.8, 0.8)
BACKGROUND_RGB = (0.105, 0.118, 0.149)
MICROTUBULE_RADIUS_UM = 0.05

# Default framing, the same rule as Marion's default camera.
DEFAULT_VIEW_DIRECTION = (0.35, -0.85, 0.4)
DEFAULT_FOV_DEG = 40.0
FRAMING_MARGIN = 1.1

# No header written by marion-data comes near this; a file without an end of
# header in its first 64 KiB is not a PLY or legacy VTK file we can read.
MAX_HEADER_BYTES = 64 * 1024


class InputError(Exception):
    """A missing or malformed input file: names the file, where it broke and why."""

    def __init__(self, path, where, why):
        super().__init__(f"{path}: {where}: {why}")


class RenderError(Exception):
    """VTK could not render the way the benchmark needs."""


# ---------------------------------------------------------------------------
# Input validation. VTK's readers do not stop at malformed data: vtkPLYReader
# corrupts the heap on a truncated binary PLY (VTK 9.1 aborts in munmap_chunk)
# and vtkPolyDataReader silently returns zero cells for a truncated legacy file.
# So every file's structure is checked here first, with numpy, before VTK reads it.
# ---------------------------------------------------------------------------

PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def read_header(path, terminator_re):
    """Returns (header text, byte offset of the body) for a file whose text header
    ends at the first match of terminator_re; throws InputError."""
    try:
        with open(path, "rb") as f:
            head = f.read(MAX_HEADER_BYTES)
    except FileNotFoundError:
        raise InputError(path, "file", "missing") from None
    except OSError as e:
        raise InputError(path, "file", f"cannot be read ({e.strerror})") from None
    match = re.search(terminator_re, head)
    if match is None:
        raise InputError(path, "header", f"no end of header in the first {MAX_HEADER_BYTES} bytes")
    try:
        text = head[: match.start()].decode("ascii")
    except UnicodeDecodeError:
        raise InputError(path, "header", "is not ASCII text") from None
    return text, match.end()


def parse_count(path, where, token):
    try:
        value = int(token)
    except ValueError:
        raise InputError(path, where, f"'{token}' is not a count") from None
    if value < 0:
        raise InputError(path, where, f"negative count {value}")
    return value


def validate_ply(path):
    """Checks a binary PLY triangle mesh completely (sizes, face sizes, indices,
    finite positions); returns {"vertices", "faces"}; throws InputError."""
    import numpy as np

    text, body = read_header(path, rb"end_header\r?\n")
    lines = text.splitlines()
    if not lines or lines[0].strip() != "ply":
        raise InputError(path, "line 1", "does not start with 'ply'")
    endian = None
    elements = []  # [name, count, [(kind, name, dtype or (count dtype, item dtype))]]
    for number, line in enumerate(lines[1:], start=2):
        where = f"line {number}"
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if len(words) != 3 or words[2] != "1.0":
                raise InputError(path, where, f"unsupported format line '{line}'")
            if words[1] == "binary_little_endian":
                endian = "<"
            elif words[1] == "binary_big_endian":
                endian = ">"
            else:
                raise InputError(path, where, f"format '{words[1]}' is not supported (binary only)")
        elif words[0] == "element":
            if len(words) != 3:
                raise InputError(path, where, f"malformed element line '{line}'")
            elements.append([words[1], parse_count(path, where, words[2]), []])
        elif words[0] == "property":
            if not elements:
                raise InputError(path, where, "property before any element")
            if len(words) == 3 and words[1] in PLY_TYPES:
                elements[-1][2].append(("scalar", words[2], PLY_TYPES[words[1]]))
            elif (len(words) == 5 and words[1] == "list" and words[2] in PLY_TYPES
                  and words[3] in PLY_TYPES):
                elements[-1][2].append(("list", words[4], (PLY_TYPES[words[2]], PLY_TYPES[words[3]])))
            else:
                raise InputError(path, where, f"unsupported property line '{line}'")
        else:
            raise InputError(path, where, f"unknown header keyword '{words[0]}'")
    if endian is None:
        raise InputError(path, "header", "no format line")

    with open(path, "rb") as f:
        data = f.read()
    offset = body
    vertices = faces = None
    for name, count, props in elements:
        where = f"byte {offset} (element {name})"
        if all(kind == "scalar" for kind, _, _ in props):
            dtype = np.dtype([(pname, endian + t) for _, pname, t in props])
            need = count * dtype.itemsize
            if len(data) - offset < need:
                raise InputError(path, where, f"truncated: {count} records need {need} bytes, "
                                 f"{len(data) - offset} left")
            records = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            offset += need
            if name == "vertex":
                vertices = records
        elif (len(props) == 1 and props[0][0] == "list"
              and props[0][1] in ("vertex_indices", "vertex_index")):
            # The fast path for the all-triangle faces marion-data writes; any
            # other face list is walked one face at a time.
            count_t, index_t = props[0][2]
            tri = np.dtype([("n", endian + count_t), ("i", endian + index_t, 3)])
            need = count * tri.itemsize
            records = None
            if len(data) - offset >= need:
                records = np.frombuffer(data, dtype=tri, count=count, offset=offset)
                others = np.flatnonzero(records["n"] != 3)
                if others.size:
                    face = int(others[0])
                    raise InputError(path, f"face {face}", f"has {records['n'][face]} vertices "
                                     "(this benchmark reads triangle meshes only)")
            if records is None:
                raise InputError(path, where, f"truncated: {count} triangles need {need} bytes, "
                                 f"{len(data) - offset} left")
            offset += need
            if name == "face":
                faces = records["i"]
        else:
            raise InputError(path, where, "elements with list properties other than face "
                             "vertex_indices are not supported")
    if offset != len(data):
        raise InputError(path, f"byte {offset}", f"{len(data) - offset} bytes after the last element")
    if vertices is None or faces is None:
        raise InputError(path, "header", "needs both a vertex and a face element")
    for axis in ("x", "y", "z"):
        if axis not in vertices.dtype.names:
            raise InputError(path, "header", f"vertex element has no '{axis}' property")
        bad = np.flatnonzero(~np.isfinite(vertices[axis]))
        if bad.size:
            raise InputError(path, f"vertex {bad[0]}", f"{axis} is not finite")
    if faces.size:
        if np.issubdtype(faces.dtype, np.signedinteger) and faces.min() < 0:
            raise InputError(path, "face element", "negative vertex index")
        if faces.max() >= len(vertices):
            bad = int(np.flatnonzero((faces >= len(vertices)).any(axis=1))[0])
            raise InputError(path, f"face {bad}", f"vertex index out of range "
                             f"(the mesh has {len(vertices)} vertices)")
    return {"vertices": int(len(vertices)), "faces": int(len(faces))}


VTK_TYPES = {
    "bit": None, "unsigned_char": "u1", "char": "i1", "unsigned_short": "u2", "short": "i2",
    "unsigned_int": "u4", "int": "i4", "unsigned_long": "u8", "long": "i8",
    "float": "f4", "double": "f8", "vtkidtype": "i4",
}
VTK_CELL_SECTIONS = ("VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS")


def validate_legacy_vtk(path):
    """Checks a binary legacy VTK POLYDATA file of centre-lines completely (section
    sizes, cell sizes, point indices, finite positions); returns {"points",
    "lines"}; throws InputError."""
    import numpy as np

    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        raise InputError(path, "file", "missing") from None
    except OSError as e:
        raise InputError(path, "file", f"cannot be read ({e.strerror})") from None
    pos = 0
    line_number = 0

    def next_line():
        nonlocal pos, line_number
        while True:
            end = data.find(b"\n", pos, pos + MAX_HEADER_BYTES)
            if end < 0:
                if pos >= len(data):
                    return None
                raise InputError(path, f"byte {pos}", "unterminated header line")
            raw = data[pos:end]
            pos = end + 1
            line_number += 1
            try:
                text = raw.decode("ascii").strip()
            except UnicodeDecodeError:
                raise InputError(path, f"line {line_number}", "is not ASCII text") from None
            if text or line_number <= 2:
                return text

    def binary_block(where, dtype, count):
        nonlocal pos
        need = count * np.dtype(dtype).itemsize
        if len(data) - pos < need:
            raise InputError(path, where, f"truncated: needs {need} bytes, {len(data) - pos} left")
        block = np.frombuffer(data, dtype=dtype, count=count, offset=pos)
        pos += need
        return block

    if not (next_line() or "").startswith("# vtk DataFile Version"):
        raise InputError(path, "line 1", "not a legacy VTK file (no '# vtk DataFile Version')")
    next_line()  # free-form title
    if next_line() != "BINARY":
        raise InputError(path, "line 3", "only BINARY legacy VTK files are supported")
    if next_line() != "DATASET POLYDATA":
        raise InputError(path, f"line {line_number}", "expected 'DATASET POLYDATA'")
    points = None
    lines = None
    sections = {}
    attribute_count = None
    while True:
        start_byte = pos
        text = next_line()
        if text is None:
            break
        words = text.split()
        keyword = words[0]
        # Text lines are counted between binary blocks, so a byte offset is what locates them.
        where = f"byte {start_byte} ({keyword})"
        if keyword == "POINTS":
            if len(words) != 3 or words[2] not in ("float", "double"):
                raise InputError(path, where, f"malformed '{text}'")
            count = parse_count(path, where, words[1])
            points = binary_block(where, ">f4" if words[2] == "float" else ">f8", 3 * count)
            points = points.reshape(count, 3)
        elif keyword in VTK_CELL_SECTIONS:
            if len(words) != 3:
                raise InputError(path, where, f"malformed '{text}' (the VTK 5 OFFSETS layout is "
                                 "not supported)")
            cells = parse_count(path, where, words[1])
            size = parse_count(path, where, words[2])
            block = binary_block(where, ">i4", size)
            sections[keyword] = (where, cells, block)
        elif keyword in ("CELL_DATA", "POINT_DATA"):
            if len(words) != 2:
                raise InputError(path, where, f"malformed '{text}'")
            attribute_count = parse_count(path, where, words[1])
            if keyword == "POINT_DATA":
                attribute_count = -attribute_count - 1  # marks a per-point count
        elif keyword == "SCALARS":
            if attribute_count is None or len(words) not in (3, 4) or words[2] not in VTK_TYPES:
                raise InputError(path, where, f"malformed or misplaced '{text}'")
            components = parse_count(path, where, words[3]) if len(words) == 4 else 1
            table = next_line()
            if table is None or not table.startswith("LOOKUP_TABLE"):
                raise InputError(path, f"line {line_number}", "expected LOOKUP_TABLE after SCALARS")
            dtype = VTK_TYPES[words[2]]
            if dtype is None:
                raise InputError(path, where, "bit arrays are not supported")
            tuples = attribute_count if attribute_count >= 0 else -attribute_count - 1
            binary_block(where, ">" + dtype, tuples * components)
        else:
            raise InputError(path, where, f"unsupported section '{keyword}'")
    if points is None:
        raise InputError(path, "end of file", "no POINTS section")
    bad = np.flatnonzero(~np.isfinite(points).all(axis=1))
    if bad.size:
        raise InputError(path, f"point {bad[0]}", "coordinate is not finite")
    for keyword, (where, cells, block) in sections.items():
        # Walk the (count, i0, i1, ...) records: counts must tile the block exactly.
        is_count = np.zeros(len(block), dtype=bool)
        at = 0
        for cell in range(cells):
            if at >= len(block):
                raise InputError(path, where, f"{keyword} cell {cell} lies past the section's size")
            n = int(block[at])
            if n < 0 or at + 1 + n > len(block):
                raise InputError(path, where, f"{keyword} cell {cell} has a bad point count {n}")
            is_count[at] = True
            at += 1 + n
        if at != len(block):
            raise InputError(path, where, f"{keyword}: {cells} cells use {at} of {len(block)} values")
        indices = block[~is_count]
        if indices.size and (indices.min() < 0 or indices.max() >= len(points)):
            raise InputError(path, where, f"{keyword} index out of range "
                             f"(the file has {len(points)} points)")
        if keyword == "LINES":
            lines = cells
    if lines is None:
        raise InputError(path, "end of file", "no LINES section (expected fibre centre-lines)")
    return {"points": int(len(points)), "lines": int(lines)}


# ---------------------------------------------------------------------------
# Arguments
# ---------------------------------------------------------------------------

def vector3(text):
    parts = text.split(",")
    try:
        values = tuple(float(p) for p in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"'{text}' is not three finite numbers X,Y,Z")
    return values


def layer_list(text):
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in LAYERS]
    if unknown or not names:
        raise argparse.ArgumentTypeError(
            f"unknown layer(s) {', '.join(unknown) or '(none given)'}; choose from {','.join(LAYERS)}")
    return [n for n in LAYERS if n in names]  # fixed order, duplicates dropped


def positive_int(text):
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value <= 0:
        raise argparse.ArgumentTypeError(f"'{text}' is not a positive integer")
    return value


def non_negative_int(text):
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError(f"'{text}' is not a non-negative integer")
    return value


def positive_float(text):
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"'{text}' is not a positive number")
    return value


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cell", required=True, help="a marion-data output folder")
    p.add_argument("--width", type=positive_int, default=1280)
    p.add_argument("--height", type=positive_int, default=720)
    p.add_argument("--frames", type=positive_int, default=60, help="timed frames (one full turn)")
    p.add_argument("--warmup", type=non_negative_int, default=5, help="untimed frames first")
    p.add_argument("--eye", type=vector3, help="camera position X,Y,Z in um")
    p.add_argument("--target", type=vector3, help="camera target X,Y,Z in um")
    p.add_argument("--up", type=vector3, help="camera up vector X,Y,Z (default 0,0,1)")
    p.add_argument("--fov", type=positive_float, default=DEFAULT_FOV_DEG,
                   help="vertical field of view in degrees")
    p.add_argument("--layers", type=layer_list, default=list(LAYERS),
                   help="comma-separated subset of " + ",".join(LAYERS))
    p.add_argument("--tube-radius", type=positive_float, default=0.15,
                   help="mitochondria tube radius in um (microtubules use 0.05)")
    p.add_argument("--tube-sides", type=positive_int, default=8)
    p.add_argument("--out-json", help="write the results here (default: stdout only)")
    p.add_argument("--screenshot", help="write the first view as a PNG here")
    args = p.parse_args(argv)
    if args.fov >= 180:
        p.error("--fov must be below 180 degrees")
    if args.tube_sides < 3:
        p.error("--tube-sides must be at least 3")
    if args.target is not None and args.eye is None:
        p.error("--target needs --eye")
    return args


# ---------------------------------------------------------------------------
# Scene
# ---------------------------------------------------------------------------

def triangle_count(polydata):
    """Returns the triangles the mapper will draw: n-2 per polygon and per strip."""
    from vtk.util.numpy_support import vtk_to_numpy

    total = 0
    for cells in (polydata.GetPolys(), polydata.GetStrips()):
        if cells.GetNumberOfCells():
            sizes = vtk_to_numpy(cells.GetOffsetsArray())
            sizes = sizes[1:] - sizes[:-1]
            total += int((sizes[sizes >= 3] - 2).sum())
    return total


def error_observer(path):
    """Returns an observer that records VTK error and warning events of a reader."""
    messages = []

    def observe(_obj, event, *_):
        messages.append(event)

    observe.messages = messages
    observe.path = path
    return observe


def build_scene(args):
    """Reads the selected layers through VTK and returns (actors by layer,
    triangles by layer, membrane or first layer bounds, setup seconds)."""
    import vtk

    actors = {}
    triangles = {}
    outputs = {}
    started = time.perf_counter()
    for layer in args.layers:
        if layer in SURFACE_FILES:
            path = os.path.join(args.cell, SURFACE_FILES[layer])
            source = vtk.vtkPLYReader()
        else:
            path = os.path.join(args.cell, FIBRE_FILES[layer])
            source = vtk.vtkPolyDataReader()
        source.SetFileName(path)
        observer = error_observer(path)
        source.AddObserver("ErrorEvent", observer)
        source.Update()
        if observer.messages:
            raise InputError(path, "file", "VTK's reader reported an error")
        if layer in FIBRE_FILES:
            tubes = vtk.vtkTubeFilter()
            tubes.SetInputConnection(source.GetOutputPort())
            radius = args.tube_radius if layer == "mitochondria" else MICROTUBULE_RADIUS_UM
            tubes.SetRadius(radius)
            tubes.SetNumberOfSides(args.tube_sides)
            tubes.CappingOn()
            tubes.Update()
            source = tubes
        output = source.GetOutput()
        outputs[layer] = output
        mapper = vtk.vtkPolyDataMapper()
        mapper.SetInputConnection(source.GetOutputPort())
        mapper.ScalarVisibilityOff()  # fibre_id must not colour the tubes
        actor = vtk.vtkActor()
        actor.SetMapper(mapper)
        actors[layer] = actor
    setup_s = time.perf_counter() - started

    colours = {"membrane": MEMBRANE_RGB, "nucleus": NUCLEUS_RGB,
               "mitochondria": MITOCHONDRIA_RGB, "microtubules": MICROTUBULE_RGB}
    for layer, actor in actors.items():
        actor.GetProperty().SetColor(*colours[layer])
        if layer == "membrane":
            actor.GetProperty().SetOpacity(MEMBRANE_OPACITY)
        triangles[layer] = triangle_count(outputs[layer])
    frame_layer = "membrane" if "membrane" in outputs else args.layers[0]
    bounds = outputs[frame_layer].GetBounds()
    return actors, triangles, bounds, frame_layer, setup_s


def default_camera(bounds, fov_deg):
    """Returns (eye, target, up) framing the box: the whole sphere around it fits
    in the vertical field of view with a 10 % margin."""
    lo = bounds[0::2]
    hi = bounds[1::2]
    if not all(math.isfinite(v) for v in bounds) or any(h < l for l, h in zip(lo, hi)):
        raise InputError("(scene)", "bounds", "the framing layer is empty; pass --eye and --target")
    target = tuple((l + h) / 2 for l, h in zip(lo, hi))
    radius = 0.5 * math.sqrt(sum((h - l) ** 2 for l, h in zip(lo, hi)))
    if radius <= 0:
        raise InputError("(scene)", "bounds", "the framing layer is a single point; pass --eye")
    norm = math.sqrt(sum(c * c for c in DEFAULT_VIEW_DIRECTION))
    direction = tuple(c / norm for c in DEFAULT_VIEW_DIRECTION)
    distance = FRAMING_MARGIN * radius / math.sin(math.radians(fov_deg) / 2)
    eye = tuple(t + distance * d for t, d in zip(target, direction))
    return eye, target, (0.0, 0.0, 1.0)


def renderer_string(window):
    """Returns the GL renderer and version strings from ReportCapabilities()."""
    report = window.ReportCapabilities() or ""
    found = {}
    for key in ("renderer", "version", "vendor"):
        match = re.search(rf"OpenGL {key} string:\s*(.*)", report)
        found[key] = match.group(1).strip() if match else "unknown"
    return found


def summarise(samples_ms):
    ordered = sorted(samples_ms)

    def percentile(q):
        # Linear interpolation between closest ranks (numpy's default).
        at = q * (len(ordered) - 1)
        low = math.floor(at)
        high = min(low + 1, len(ordered) - 1)
        return ordered[low] + (ordered[high] - ordered[low]) * (at - low)

    return {"median": percentile(0.5), "mean": sum(ordered) / len(ordered),
            "p90": percentile(0.9), "min": ordered[0], "max": ordered[-1]}


def run(args):
    if not os.path.isdir(args.cell):
        raise InputError(args.cell, "folder", "missing or not a directory")
    inputs = {}
    for layer in args.layers:
        if layer in SURFACE_FILES:
            path = os.path.join(args.cell, SURFACE_FILES[layer])
            inputs[layer] = validate_ply(path)
        else:
            path = os.path.join(args.cell, FIBRE_FILES[layer])
            inputs[layer] = validate_legacy_vtk(path)

    try:
        import vtk
    except ImportError as e:
        raise RenderError(f"{sys.executable} cannot import vtk ({e}); install Debian's "
                          "python3-vtk9 and run this with /usr/bin/python3") from None

    if not os.environ.get("DISPLAY"):
        raise RenderError("DISPLAY is not set: Debian's VTK renders through X11 only; "
                          "use run_vtk_reference.sh, which starts Xvfb")
    actors, triangles, bounds, frame_layer, setup_s = build_scene(args)

    # Marion renders without MSAA; keep VTK's default of 8 samples out of the comparison.
    vtk.vtkOpenGLRenderWindow.SetGlobalMaximumNumberOfMultiSamples(0)
    window = vtk.vtkRenderWindow()
    window.SetMultiSamples(0)
    window.SetAlphaBitPlanes(1)  # depth peeling composites through destination alpha
    window.SetSize(args.width, args.height)
    window.SetPosition(0, 0)
    window.SetWindowName("Marion VTK reference")
    if not window.IsA("vtkXOpenGLRenderWindow"):
        raise RenderError(f"expected an on-screen X11 window, VTK made a {window.GetClassName()}")
    renderer = vtk.vtkRenderer()
    window.AddRenderer(renderer)
    renderer.SetBackground(*BACKGROUND_RGB)
    renderer.SetUseDepthPeeling(1)
    renderer.SetMaximumNumberOfPeels(8)
    renderer.SetOcclusionRatio(0.0)  # peel until done (or 8 peels), no early exit
    for actor in actors.values():
        renderer.AddActor(actor)

    if args.eye is None:
        eye, target, up = default_camera(bounds, args.fov)
    else:
        eye = args.eye
        target = args.target if args.target is not None else default_camera(bounds, args.fov)[1]
        up = (0.0, 0.0, 1.0)
    if args.up is not None:
        up = args.up
    view = [t - e for e, t in zip(eye, target)]
    if math.sqrt(sum(v * v for v in view)) == 0:
        raise RenderError("the camera's eye and target coincide")
    side = (view[1] * up[2] - view[2] * up[1], view[2] * up[0] - view[0] * up[2],
            view[0] * up[1] - view[1] * up[0])
    if math.sqrt(sum(c * c for c in side)) < 1e-9 * math.sqrt(sum(v * v for v in view)):
        raise RenderError("the camera's up vector is parallel to its view direction (or zero)")
    camera = renderer.GetActiveCamera()
    camera.SetPosition(*eye)
    camera.SetFocalPoint(*target)
    camera.SetViewUp(*up)
    camera.SetViewAngle(args.fov)  # VTK's view angle is vertical, like Marion's fov
    renderer.ResetCameraClippingRange()

    wait = getattr(window, "WaitForCompletion", None)
    if wait is None:
        raise RenderError("this VTK has no vtkRenderWindow.WaitForCompletion(); "
                          "the frame times would not include the GPU's work")

    started = time.perf_counter()
    window.Render()
    wait()
    first_frame_ms = (time.perf_counter() - started) * 1000
    actual = tuple(window.GetActualSize())
    if actual != (args.width, args.height):
        raise RenderError(f"the window is {actual[0]}x{actual[1]}, not {args.width}x{args.height} "
                          "(is the X screen large enough?)")
    gl = renderer_string(window)
    dual = bool(renderer.IsDualDepthPeelingSupported())

    for _ in range(args.warmup):
        window.Render()
        wait()

    step = 360.0 / args.frames
    samples_ms = []
    cpu_samples_ms = []
    peeled_frames = 0
    for _ in range(args.frames):
        # process_time() sums all of this process's threads, llvmpipe's rasteriser
        # threads included; on a shared machine it moves far less than wall time.
        started_cpu = time.process_time()
        started = time.perf_counter()
        camera.Azimuth(step)
        renderer.ResetCameraClippingRange()  # what an interactor does after each move
        window.Render()
        wait()
        samples_ms.append((time.perf_counter() - started) * 1000)
        cpu_samples_ms.append((time.process_time() - started_cpu) * 1000)
        peeled_frames += 1 if renderer.GetLastRenderingUsedDepthPeeling() else 0

    if args.screenshot:
        # After a whole turn the camera is back at the first view.
        grab = vtk.vtkWindowToImageFilter()
        grab.SetInput(window)
        grab.SetInputBufferTypeToRGB()
        grab.ReadFrontBufferOff()
        grab.Update()
        writer = vtk.vtkPNGWriter()
        writer.SetFileName(args.screenshot)
        writer.SetInputConnection(grab.GetOutputPort())
        writer.Write()
        if not os.path.isfile(args.screenshot):
            raise RenderError(f"vtkPNGWriter did not write {args.screenshot}")

    result = {
        "tool": "vtk",
        "vtk_version": vtk.vtkVersion.GetVTKVersion(),
        "gl_renderer": gl["renderer"],
        "gl_version": gl["version"],
        "width": args.width,
        "height": args.height,
        "frames": args.frames,
        "warmup": args.warmup,
        "cell": os.path.basename(os.path.normpath(args.cell)),
        "layers": args.layers,
        "inputs": inputs,
        "triangles": triangles,
        "triangles_total": sum(triangles.values()),
        "tube_radius_um": {"mitochondria": args.tube_radius, "microtubules": MICROTUBULE_RADIUS_UM},
        "tube_sides": args.tube_sides,
        "camera": {"eye": list(eye), "target": list(target), "up": list(up), "fov_deg": args.fov,
                   "framed_layer": frame_layer if args.eye is None else None},
        "setup_s": setup_s,
        "first_frame_ms": first_frame_ms,
        "frame_ms": summarise(samples_ms),
        "frame_ms_samples": samples_ms,
        "frame_cpu_ms": summarise(cpu_samples_ms),
        "load_average_1min": os.getloadavg()[0],
        "cpu_count": os.cpu_count(),
        "depth_peeling_used": peeled_frames == args.frames,
        "depth_peeling_frames": peeled_frames,
        "depth_peeling_algorithm": "dual" if dual else "single",
        "max_peels": renderer.GetMaximumNumberOfPeels(),
        "multisamples": window.GetMultiSamples(),
    }
    text = json.dumps(result, indent=2)
    if args.out_json:
        with open(args.out_json + ".tmp", "w") as f:
            f.write(text + "\n")
        os.replace(args.out_json + ".tmp", args.out_json)
    print(text)
    window.Finalize()
    return result


def main(argv=None):
    args = parse_args(argv if argv is not None else sys.argv[1:])
    try:
        import numpy  # noqa: F401  (the validators need it; fail early and clearly)
    except ImportError:
        print("vtk_reference: error: numpy is missing (install python3-numpy)", file=sys.stderr)
        return 2
    try:
        run(args)
    except InputError as e:
        print(f"vtk_reference: error: {e}", file=sys.stderr)
        return 2
    except RenderError as e:
        print(f"vtk_reference: error: {e}", file=sys.stderr)
        return 3
    return 0


if __name__ == "__main__":
    sys.exit(main())
