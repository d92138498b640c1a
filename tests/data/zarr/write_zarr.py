#!/usr/bin/python3
"""Writes OME-Zarr test images for ZarrReaderTest and OmeZarrCellTest.

    write_zarr.py OUT.ome.zarr '{"format": 2, "shape": [2, 3, 20, 17], ...}'

Zarr v2 (OME-NGFF 0.4) is written with Debian's python3-zarr 2.13, so the
chunks are what the reference implementation writes. Zarr v3 (OME-NGFF 0.5),
which zarr 2.13 cannot write, is written here by hand from the specification
(https://zarr-specs.readthedocs.io/en/latest/v3/core/ and
.../v3/codecs/sharding-indexed/), chunks encoded with numcodecs, the shard
index checksummed with a CRC-32C written below (numcodecs 0.11 has none).

Configuration keys (all but "shape" optional):
  format      2 or 3
  shape       array shape of level 0, in the order of "axes"
  axes        axis names in array order, e.g. "czyx", "tczyx", "zyx"
  dtype       uint8, uint16, int8, int16, float32, float64, uint32, ...
  endian      "<" or ">"
  chunks      chunk shape (inner chunks when sharded)
  shards      Zarr v3: shard shape; the array is then sharded
  index_location  "end" or "start"
  index_crc   whether the shard index has a crc32c codec (default true)
  compressor  none, blosc-lz4, blosc-zstd, blosc-blosclz, blosc-zlib, zstd, zlib, gzip
  clevel      compression level
  separator   "." or "/" (v2 dimension_separator; v3 chunk key separator)
  key_encoding  v3: "default" or "v2"
  order       v2: "C" or "F"
  levels      pyramid levels; level L subsamples y and x by 2^L
  scale, translation  level 0's per-axis transformations
  multiscale_scale    a multiscale-level scale
  units       {"x": "nanometer", ...}; default micrometer; null omits
  channels    omero channel labels
  fill_value  the arrays' fill value
  missing     chunk grid indices (inner chunks when sharded) not written
  raw         a file of raw samples (C order, native order, "raw_dtype") to
              store instead of the test pattern
The test pattern: v = x + 3y + 7z + 50c + 13t, stored as uint8 v % 256,
uint16 v + 1000, int8 v % 200 - 100, int16 3v - 1000, float v / 2 - 3.25.
"""

import itertools
import json
import os
import struct
import sys

import numpy as np
import numcodecs

AXIS_TYPES = {"t": "time", "c": "channel", "z": "space", "y": "space", "x": "space"}
COEFFICIENTS = {"x": 1, "y": 3, "z": 7, "c": 50, "t": 13}


def crc32c(data):
    table = crc32c.table
    if table is None:
        table = []
        for i in range(256):
            value = i
            for _ in range(8):
                value = (value >> 1) ^ 0x82F63B78 if value & 1 else value >> 1
            table.append(value)
        crc32c.table = table
    crc = 0xFFFFFFFF
    for byte in data:
        crc = table[(crc ^ byte) & 0xFF] ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


crc32c.table = None


def pattern(shape, axes, dtype):
    v = np.zeros(shape, dtype=np.int64)
    for d, name in enumerate(axes):
        index_shape = [1] * len(shape)
        index_shape[d] = shape[d]
        v = v + COEFFICIENTS[name] * np.arange(shape[d]).reshape(index_shape)
    kind = np.dtype(dtype)
    base = kind.newbyteorder("=")
    if base == np.uint8:
        return (v % 256).astype(kind)
    if base == np.uint16:
        return (v + 1000).astype(kind)
    if base == np.int8:
        return (v % 200 - 100).astype(kind)
    if base == np.int16:
        return (3 * v - 1000).astype(kind)
    if base.kind in "ui":
        return v.astype(kind)
    return (v / 2.0 - 3.25).astype(kind)


def v2_compressor(name, clevel):
    if name == "none":
        return None
    if name.startswith("blosc-"):
        cname = name[len("blosc-"):]
        shuffle = numcodecs.Blosc.BITSHUFFLE if cname == "zstd" else numcodecs.Blosc.SHUFFLE
        return numcodecs.Blosc(cname=cname, clevel=5 if clevel is None else clevel,
                               shuffle=shuffle)
    if name == "zstd":
        return numcodecs.Zstd(level=3 if clevel is None else clevel)
    if name == "zlib":
        return numcodecs.Zlib(level=5 if clevel is None else clevel)
    if name == "gzip":
        return numcodecs.GZip(level=5 if clevel is None else clevel)
    raise SystemExit(f"write_zarr: unknown compressor {name}")


def v3_compressor(name, clevel, itemsize):
    """(numcodecs codec or None, v3 codec metadata or None)"""
    if name == "none":
        return None, None
    if name.startswith("blosc-"):
        cname = name[len("blosc-"):]
        codec = v2_compressor(name, clevel)
        shuffle = "bitshuffle" if cname == "zstd" else "shuffle"
        return codec, {"name": "blosc", "configuration": {
            "cname": cname, "clevel": codec.clevel, "shuffle": shuffle, "typesize": itemsize,
            "blocksize": 0}}
    if name == "zstd":
        level = 3 if clevel is None else clevel
        return numcodecs.Zstd(level=level), {"name": "zstd", "configuration": {
            "level": level, "checksum": False}}
    if name == "gzip":
        level = 5 if clevel is None else clevel
        return numcodecs.GZip(level=level), {"name": "gzip", "configuration": {"level": level}}
    raise SystemExit(f"write_zarr: compressor {name} is not a Zarr v3 codec")


def multiscales(config, axes, levels, version):
    units = {name: "micrometer" for name in axes if AXIS_TYPES[name] == "space"}
    units.update(config.get("units", {}))
    axis_list = []
    for name in axes:
        entry = {"name": name, "type": AXIS_TYPES[name]}
        if units.get(name) is not None:
            entry["unit"] = units[name]
        axis_list.append(entry)
    scale0 = config.get("scale", [1.0] * len(axes))
    datasets = []
    for level in range(levels):
        scale = [s * (2 ** level if name in "yx" else 1) for s, name in zip(scale0, axes)]
        transforms = [{"type": "scale", "scale": scale}]
        if "translation" in config:
            transforms.append({"type": "translation", "translation": config["translation"]})
        datasets.append({"path": str(level), "coordinateTransformations": transforms})
    multiscale = {"version": version, "name": "test", "axes": axis_list, "datasets": datasets}
    if version == "0.5":
        del multiscale["version"]
    if "multiscale_scale" in config:
        multiscale["coordinateTransformations"] = [
            {"type": "scale", "scale": config["multiscale_scale"]}]
    attributes = {"multiscales": [multiscale]}
    if "channels" in config:
        attributes["omero"] = {"channels": [{"label": label, "active": True}
                                            for label in config["channels"]]}
    return attributes


def level_data(data, axes, level):
    index = tuple(slice(None, None, 2 ** level) if name in "yx" else slice(None)
                  for name in axes)
    return np.ascontiguousarray(data[index])


def write_v2(out, config, data, axes, levels):
    import zarr
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, ".zgroup"), "w") as f:
        json.dump({"zarr_format": 2}, f)
    with open(os.path.join(out, ".zattrs"), "w") as f:
        json.dump(multiscales(config, axes, levels, "0.4"), f, indent=1)
    for level in range(levels):
        values = level_data(data, axes, level)
        array = zarr.open_array(
            os.path.join(out, str(level)), mode="w", shape=values.shape,
            chunks=config.get("chunks", values.shape), dtype=values.dtype,
            compressor=v2_compressor(config.get("compressor", "none"), config.get("clevel")),
            fill_value=config.get("fill_value", 0), order=config.get("order", "C"),
            dimension_separator=config.get("separator", "."), write_empty_chunks=True)
        array[...] = values
        for index in config.get("missing", []) if level == 0 else []:
            key = config.get("separator", ".").join(str(i) for i in index)
            os.remove(os.path.join(out, str(level), key))


def grid(shape, chunks):
    return [range(-(-s // c)) for s, c in zip(shape, chunks)]


def block(values, origin, shape, fill):
    out = np.full(shape, fill, dtype=values.dtype)
    region = tuple(slice(o, min(o + s, n)) for o, s, n in zip(origin, shape, values.shape))
    part = values[region]
    out[tuple(slice(0, p) for p in part.shape)] = part
    return out


def encode_v3_chunk(chunk, compressor):
    raw = chunk.tobytes(order="C")
    return raw if compressor is None else bytes(compressor.encode(chunk))


def write_v3(out, config, data, axes, levels):
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "zarr.json"), "w") as f:
        json.dump({"zarr_format": 3, "node_type": "group", "attributes": {
            "ome": dict(version="0.5", **multiscales(config, axes, levels, "0.5"))}}, f, indent=1)
    fill = config.get("fill_value", 0)
    separator = config.get("separator", "/")
    encoding = config.get("key_encoding", "default")
    missing = {tuple(index) for index in config.get("missing", [])}
    for level in range(levels):
        values = level_data(data, axes, level)
        endian = config.get("endian", "<")
        values = values.astype(values.dtype.newbyteorder(endian))
        chunks = config.get("chunks", list(values.shape))
        shards = config.get("shards")
        compressor, compressor_meta = v3_compressor(config.get("compressor", "none"),
                                                    config.get("clevel"), values.dtype.itemsize)
        bytes_codec = {"name": "bytes", "configuration": {
            "endian": "big" if endian == ">" else "little"}}
        inner_codecs = [bytes_codec] + ([compressor_meta] if compressor_meta else [])
        if shards:
            index_codecs = [{"name": "bytes", "configuration": {"endian": "little"}}]
            if config.get("index_crc", True):
                index_codecs.append({"name": "crc32c"})
            codecs = [{"name": "sharding_indexed", "configuration": {
                "chunk_shape": chunks, "codecs": inner_codecs, "index_codecs": index_codecs,
                "index_location": config.get("index_location", "end")}}]
            grid_shape = shards
        else:
            codecs = inner_codecs
            grid_shape = chunks
        directory = os.path.join(out, str(level))
        os.makedirs(directory, exist_ok=True)
        with open(os.path.join(directory, "zarr.json"), "w") as f:
            json.dump({
                "zarr_format": 3, "node_type": "array", "shape": list(values.shape),
                "data_type": np.dtype(config.get("dtype", "uint8")).name,
                "chunk_grid": {"name": "regular", "configuration": {"chunk_shape": grid_shape}},
                "chunk_key_encoding": {"name": encoding,
                                       "configuration": {"separator": separator}},
                "fill_value": fill, "codecs": codecs,
                "dimension_names": list(axes)}, f, indent=1)

        def key(index):
            parts = (["c"] if encoding == "default" else []) + [str(i) for i in index]
            return os.path.join(directory, *separator.join(parts).split("/"))

        for outer in itertools.product(*grid(values.shape, grid_shape)):
            origin = [i * s for i, s in zip(outer, grid_shape)]
            if not shards:
                if level == 0 and tuple(outer) in missing:
                    continue
                payload = encode_v3_chunk(block(values, origin, chunks, fill), compressor)
            else:
                per_shard = [s // c for s, c in zip(shards, chunks)]
                count = int(np.prod(per_shard))
                index_size = 16 * count + (4 if config.get("index_crc", True) else 0)
                at_start = config.get("index_location", "end") == "start"
                body = bytearray()
                entries = []
                for inner in itertools.product(*[range(n) for n in per_shard]):
                    inner_origin = [o + i * c for o, i, c in zip(origin, inner, chunks)]
                    global_index = tuple(o // c for o, c in zip(inner_origin, chunks))
                    if any(o >= n for o, n in zip(inner_origin, values.shape)) or (
                            level == 0 and global_index in missing):
                        entries.append((2 ** 64 - 1, 2 ** 64 - 1))
                        continue
                    encoded = encode_v3_chunk(block(values, inner_origin, chunks, fill),
                                              compressor)
                    entries.append(((index_size if at_start else 0) + len(body), len(encoded)))
                    body += encoded
                if all(e[0] == 2 ** 64 - 1 for e in entries):
                    continue
                index = b"".join(struct.pack("<QQ", o, n) for o, n in entries)
                if config.get("index_crc", True):
                    index += struct.pack("<I", crc32c(index))
                payload = index + bytes(body) if at_start else bytes(body) + index
            path = key(outer)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            with open(path, "wb") as f:
                f.write(payload)


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__)
    out, config = sys.argv[1], json.loads(sys.argv[2])
    shape = config["shape"]
    axes = config.get("axes", "czyx")
    dtype = np.dtype(config.get("dtype", "uint8")).newbyteorder(config.get("endian", "<"))
    if "raw" in config:
        data = np.fromfile(config["raw"], dtype=config.get("raw_dtype", "uint8")).reshape(shape)
        data = data.astype(dtype)
    else:
        data = pattern(shape, axes, dtype)
    levels = config.get("levels", 1)
    if config.get("format", 2) == 3:
        write_v3(out, config, data, axes, levels)
    else:
        write_v2(out, config, data, axes, levels)


if __name__ == "__main__":
    main()
