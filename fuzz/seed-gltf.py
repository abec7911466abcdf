#!/usr/bin/env python3
"""Writes a unit cube as cube.gltf (buffer in a data: URI) and cube.glb into the folders given
(the glTF and GLB seeds of fuzz/seed-shell-corpus.sh: no shared fixture is a glTF)."""
import base64, json, struct, sys

pos = [(x, y, z) for z in (0, 1) for y in (0, 1) for x in (0, 1)]
quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
idx = [i for a, b, c, d in quads for i in (a, b, c, a, c, d)]
vbytes = b"".join(struct.pack("<3f", *p) for p in pos)
ibytes = b"".join(struct.pack("<H", i) for i in idx)
ibytes += b"\0" * (-len(ibytes) % 4)
buf = vbytes + ibytes
def doc(uri):
    b = {"byteLength": len(buf)}
    if uri:
        b["uri"] = uri
    return {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [b],
        "bufferViews": [{"buffer": 0, "byteLength": len(vbytes)},
                        {"buffer": 0, "byteOffset": len(vbytes), "byteLength": len(idx) * 2}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 8, "type": "VEC3",
                       "min": [0, 0, 0], "max": [1, 1, 1]},
                      {"bufferView": 1, "componentType": 5123, "count": len(idx), "type": "SCALAR"}],
    }
gltf_dir, glb_dir = sys.argv[1], sys.argv[2]
uri = "data:application/octet-stream;base64," + base64.b64encode(buf).decode()
open(f"{gltf_dir}/cube.gltf", "w").write(json.dumps(doc(uri)))
js = json.dumps(doc(None)).encode()
js += b" " * (-len(js) % 4)
body = struct.pack("<II", len(js), 0x4E4F534A) + js + struct.pack("<II", len(buf), 0x004E4942) + buf
open(f"{glb_dir}/cube.glb", "wb").write(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)
