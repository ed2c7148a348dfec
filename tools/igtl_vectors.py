#!/usr/bin/env python3
"""Generate the OpenIGTLink test vectors in fixtures/igtl/ with pyigtl (an independent
implementation of the protocol).

    python3 -m venv .venv && .venv/bin/pip install pyigtl==0.3.4 numpy
    .venv/bin/python tools/igtl_vectors.py [--out fixtures/igtl]

Writes one .bin file per message (the exact bytes of pyigtl's ``Message.pack()``, or a
documented derivation of them) and ``vectors.json``, the sidecar the Rust tests check every
decoded field against. Expected pixel values come from the numpy arrays given to pyigtl;
header and image-header fields are read back from the bytes with Python's ``struct`` (not
with the Rust decoder under test). Everything is deterministic: timestamps are fixed binary
fractions, so running this again must reproduce the committed files byte for byte (the test
``igtl/tests/regenerate.rs`` checks that).
"""

import argparse
import importlib.metadata
import json
import os
import struct
import sys

import numpy as np
import pyigtl
from pyigtl.messages import CRC64

PYIGTL_VERSION = "0.3.4"

# (seconds, fraction of 2^32) of every timestamp below is exact: .5 -> 0x80000000, .25 -> 0x40000000.
TS_A = 1700000000.5
TS_B = 1700000001.25
TS_C = 1700000002.75

SPACING_MATRIX = [  # 0.3 mm lateral (i), 0.2 mm axial (j), origin (10, -5, 2) mm
    [0.3, 0.0, 0.0, 10.0],
    [0.0, 0.2, 0.0, -5.0],
    [0.0, 0.0, 1.0, 2.0],
    [0.0, 0.0, 0.0, 1.0],
]


def frame(dtype, rows, cols, f):
    """A (1, rows, cols) array - pyigtl's (k, j, i) order for a 2-D frame - with pixel f(j, i)."""
    a = np.zeros((1, rows, cols), dtype=dtype)
    for j in range(rows):
        for i in range(cols):
            a[0, j, i] = f(j, i)
    return a


def image(arr, ts, device, version=1, metadata=None, message_id=0, matrix=None, coord=None):
    m = pyigtl.ImageMessage(arr, timestamp=ts, device_name=device, ijk_to_world_matrix=matrix,
                            world_coordinate_system=coord)
    m.header_version = version
    m.message_id = message_id
    m.metadata = dict(metadata or {})
    return m


def to_big_endian(msg, scalar_size):
    """pyigtl 0.3.4 packs only native/little-endian arrays (a '>u2' dtype is not found in its
    scalar-type table), so big-endian vectors are derived: swap each pixel's bytes, set the image
    header's endianness byte to 1 and recompute the CRC with pyigtl's CRC64."""
    version, body_size = struct.unpack("> H", msg[:2])[0], struct.unpack("> Q", msg[42:50])[0]
    body = bytearray(msg[58:])
    start = 12 if version == 2 else 0
    if version == 2:
        _, mh, ms, _ = struct.unpack("> H H I I", bytes(body[:12]))
        end = len(body) - (mh + ms)
    else:
        end = len(body)
    assert body[start + 4] == 2
    body[start + 4] = 1
    pixels = body[start + 72:end]
    swapped = b"".join(bytes(reversed(pixels[n:n + scalar_size])) for n in range(0, len(pixels), scalar_size))
    body[start + 72:end] = swapped
    assert len(body) == body_size
    return msg[:50] + struct.pack("> Q", CRC64(bytes(body))) + bytes(body)


def vectors():
    """(file stem, message or bytes, description, expected pixels or None, expected error or None)."""
    u8 = frame(np.uint8, 4, 8, lambda j, i: 16 * j + i)
    u16 = lambda order: frame(np.dtype(order + "u2"), 3, 5, lambda j, i: 0x8000 + 0x0102 * (5 * j + i))
    f32 = lambda order: frame(np.dtype(order + "f4"), 3, 4, lambda j, i: 0.25 * (4 * j + i) - 1.0)
    out = []
    worked = image(u8, TS_A, "Probe").pack()
    out.append(("image_u8_v1_8x4", worked,
                "uint8 8 wide x 4 high, header v1, identity matrix: the worked example of docs/openigtlink.md",
                u8, None))
    crc0 = worked[:50] + b"\0" * 8 + worked[58:]
    out.append(("image_u8_v1_8x4_crc0", crc0,
                "derived: image_u8_v1_8x4 with the header CRC set to 0 (a sender that does not compute it)",
                u8, None))
    out.append(("image_u8_v1_ts0", image(frame(np.uint8, 3, 4, lambda j, i: 255 - 10 * (4 * j + i)), 0, "US").pack(),
                "uint8 4 x 3, timestamp 0 (the receiver uses its arrival time)",
                frame(np.uint8, 3, 4, lambda j, i: 255 - 10 * (4 * j + i)), None))
    out.append(("image_u16_le_v1_5x3", image(u16("<"), TS_B, "ProbeU16", matrix=SPACING_MATRIX).pack(),
                "uint16 little-endian pixels, 5 x 3, spacing 0.3 x 0.2 mm, origin (10, -5, 2)", u16("<"), None))
    out.append(("image_u16_be_v1_5x3",
                to_big_endian(image(u16("<"), TS_B, "ProbeU16BE", matrix=SPACING_MATRIX).pack(), 2),
                "derived: the uint16 frame packed by pyigtl (as ProbeU16BE), pixels byte-swapped, endianness "
                "byte set to 1 (big), CRC recomputed; pyigtl 0.3.4 cannot pack a big-endian array itself",
                u16("<"), None))
    out.append(("image_f32_le_v2_4x3",
                image(f32("<"), TS_C, "ProbeF32", version=2, metadata={"ProbeModel": "C5-2", "DepthMm": "60"},
                      message_id=7).pack(),
                "float32 little-endian, 4 x 3, header v2 (OpenIGTLink 3) with message id 7 and two metadata entries",
                f32("<"), None))
    out.append(("image_f32_be_v2_4x3",
                to_big_endian(image(f32("<"), TS_C, "ProbeF32BE", version=2, coord="ras",
                                    matrix=SPACING_MATRIX).pack(), 4),
                "derived: float32 4 x 3 packed by pyigtl with header v2, no metadata entries (2-byte count only), "
                "RAS; pixels byte-swapped to big-endian, endianness byte 1, CRC recomputed",
                f32("<"), None))
    # Messages the decoder must reject, each with its named reason.
    out.append(("reject_int16_v1", image(frame(np.int16, 2, 3, lambda j, i: -j - i), TS_A, "Probe").pack(),
                "int16 pixels: a scalar type OpenIGTLink defines but a frame does not accept", None,
                "UnsupportedScalarType"))
    out.append(("reject_rgb_v1", image(np.zeros((1, 2, 3, 3), dtype=np.uint8), TS_A, "Probe").pack(),
                "3-component (RGB) uint8 image", None, "UnsupportedComponents"))
    out.append(("reject_volume_v1", image(np.zeros((2, 3, 4), dtype=np.uint8), TS_A, "Probe").pack(),
                "a 4 x 3 x 2 volume (k = 2)", None, "NotA2dFrame"))
    out.append(("reject_2d_array_v1", image(np.zeros((4, 8), dtype=np.uint8), TS_A, "Probe").pack(),
                "pyigtl given a 2-D (H, W) array packs size (1, W, H): give it (1, H, W) instead", None,
                "NotA2dFrame"))
    out.append(("reject_transform_v1", pyigtl.TransformMessage(np.eye(4), timestamp=TS_A, device_name="Tracker").pack(),
                "a TRANSFORM message: not an image, skipped", None, "UnknownMessageType"))
    return out


def parse(msg):
    """Header and image-header fields read back with struct (independent of the Rust decoder)."""
    version, mtype, device, secs, frac, body_size, crc = struct.unpack("> H 12s 20s I I Q Q", msg[:58])
    body = msg[58:]
    assert len(body) == body_size
    assert crc in (0, CRC64(body))
    d = {
        "header": {
            "version": version,
            "type": mtype.rstrip(b"\0").decode(),
            "device_name": device.rstrip(b"\0").decode(),
            "timestamp_seconds": secs,
            "timestamp_fraction": frac,
            "body_size": body_size,
            "crc": f"{crc:016x}",
        }
    }
    content = body
    d["extended"] = None
    d["metadata"] = []
    if version == 2:
        ext, mh, ms, mid = struct.unpack("> H H I I", body[:12])
        d["extended"] = {"extended_header_size": ext, "metadata_header_size": mh, "metadata_size": ms,
                         "message_id": mid}
        content = body[ext:len(body) - (mh + ms)]
        meta = body[len(body) - (mh + ms):]
        count = struct.unpack("> H", meta[:2])[0]
        at = mh
        for n in range(count):
            ks, enc, vs = struct.unpack("> H H I", meta[2 + 8 * n:10 + 8 * n])
            d["metadata"].append([meta[at:at + ks].decode(), meta[at + ks:at + ks + vs].decode()])
            at += ks + vs
    if d["header"]["type"] == "IMAGE":
        v = struct.unpack("> H B B B B H H H 12f H H H H H H", content[:72])
        d["image"] = {
            "version": v[0], "components": v[1], "scalar_type": v[2], "endianness": v[3], "coordinate": v[4],
            "size": list(v[5:8]), "matrix": [float(x) for x in v[8:20]],
            "subvolume_offset": list(v[20:23]), "subvolume_size": list(v[23:26]),
        }
        d["pixel_bytes"] = len(content) - 72
    return d


def main():
    # The installed distribution's version (pyigtl 0.3.4's own __version__ still says 0.3.2).
    found = importlib.metadata.version("pyigtl")
    if found != PYIGTL_VERSION:
        sys.exit(f"error: pyigtl {PYIGTL_VERSION} required, found {found}")
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "fixtures", "igtl"))
    out_dir = ap.parse_args().out
    os.makedirs(out_dir, exist_ok=True)
    entries = []
    stream = b""
    stream_expect = []
    for stem, msg, description, pixels, error in vectors():
        with open(os.path.join(out_dir, stem + ".bin"), "wb") as f:
            f.write(msg)
        e = {"file": stem + ".bin", "description": description}
        e["source"] = ("derived from pyigtl bytes" if description.startswith("derived") else
                       f"pyigtl {PYIGTL_VERSION} Message.pack()")
        if error:
            e["error"] = error
        else:
            e.update(parse(msg))
            e["rows"], e["cols"] = int(pixels.shape[1]), int(pixels.shape[2])
            e["pixel_type"] = {np.uint8: "u8", np.uint16: "u16", np.float32: "f32"}[pixels.dtype.type]
            assert e["image"]["endianness"] == (1 if "big-endian" in description else 2)
            e["pixels"] = [x.item() for x in pixels.reshape(-1)]
            # pyigtl itself must read back what it wrote.
            head = pyigtl.MessageBase.parse_header(msg[:58])
            back = pyigtl.MessageBase.create_message(head["message_type"])
            back.unpack(head, msg[58:])
            assert np.array_equal(back.image, pixels)
        entries.append(e)
        if stem in ("reject_transform_v1", "image_u8_v1_8x4", "image_f32_le_v2_4x3", "reject_int16_v1",
                    "image_u16_be_v1_5x3"):
            stream += msg
            stream_expect.append(stem)
    with open(os.path.join(out_dir, "stream_mixed.bin"), "wb") as f:
        f.write(stream)
    doc = {
        "generator": "tools/igtl_vectors.py",
        "pyigtl": PYIGTL_VERSION,
        "vectors": entries,
        "stream": {"file": "stream_mixed.bin", "messages": stream_expect,
                   "description": "the listed vectors concatenated, as one TCP stream would carry them"},
    }
    with open(os.path.join(out_dir, "vectors.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
