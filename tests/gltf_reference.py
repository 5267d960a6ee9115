"""For the glTF tests: a small writer of glTF files from numpy arrays, and an independent glTF
evaluator written from the specification (scipy rotations, one node and one key at a time),
so the project's reader, animation system and skinning are checked against it, not themselves."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

FLOAT, UINT16, UINT8, UINT32 = 5126, 5123, 5121, 5125
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
DTYPE = {FLOAT: "<f4", UINT16: "<u2", UINT8: "u1", UINT32: "<u4"}


class Builder:
    """Accumulates a glTF document and one binary buffer; ``save`` writes .gltf or .glb."""

    def __init__(self):
        self.doc = {"asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": []}], "nodes": [],
                    "buffers": [], "bufferViews": [], "accessors": []}
        self.blob = bytearray()

    def accessor(self, values, type_, component=FLOAT, normalized=False) -> int:
        array = np.ascontiguousarray(values, dtype=DTYPE[component])
        while len(self.blob) % 4:
            self.blob.append(0)
        self.doc["bufferViews"].append({"buffer": 0, "byteOffset": len(self.blob), "byteLength": array.nbytes})
        self.blob += array.tobytes()
        count = array.size // WIDTH[type_]
        accessor = {"bufferView": len(self.doc["bufferViews"]) - 1, "componentType": component,
                    "count": count, "type": type_}
        if normalized:
            accessor["normalized"] = True
        if type_ == "VEC3" and component == FLOAT:  # POSITION needs its bounds
            flat = array.reshape(count, 3)
            accessor["min"], accessor["max"] = flat.min(0).tolist(), flat.max(0).tolist()
        self.doc["accessors"].append(accessor)
        return len(self.doc["accessors"]) - 1

    def node(self, root=False, **fields) -> int:
        self.doc["nodes"].append({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in fields.items()})
        if root:
            self.doc["scenes"][0]["nodes"].append(len(self.doc["nodes"]) - 1)
        return len(self.doc["nodes"]) - 1

    def add(self, kind: str, item: dict) -> int:
        self.doc.setdefault(kind, []).append(item)
        return len(self.doc[kind]) - 1

    def save(self, path: Path) -> Path:
        while len(self.blob) % 4:
            self.blob.append(0)
        doc = json.loads(json.dumps(self.doc))
        if path.suffix == ".glb":
            doc["buffers"] = [{"byteLength": len(self.blob)}]
            text = json.dumps(doc).encode()
            text += b" " * (-len(text) % 4)
            body = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(self.blob), b"BIN\0") + bytes(self.blob)
            path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(body)) + body)
        else:
            uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.blob)).decode()
            doc["buffers"] = [{"byteLength": len(self.blob), "uri": uri}]
            path.write_text(json.dumps(doc, indent=1))
        return path


# ---- the evaluator ------------------------------------------------------------------------------
class Evaluator:
    """World matrices and skinned vertices of a glTF document, from the specification alone."""

    def __init__(self, path: Path):
        data = Path(path).read_bytes()
        if data[:4] == b"glTF":
            json_length = struct.unpack("<I", data[12:16])[0]
            self.doc = json.loads(data[20:20 + json_length])
            self.buffers = [data[20 + json_length + 8:]]
        else:
            self.doc = json.loads(data)
            self.buffers = [base64.b64decode(b["uri"].split(",", 1)[1]) for b in self.doc["buffers"]]

    def read(self, index: int) -> np.ndarray:
        a = self.doc["accessors"][index]
        view = self.doc["bufferViews"][a["bufferView"]]
        width = WIDTH[a["type"]]
        dtype = np.dtype(DTYPE[a["componentType"]])
        start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
        stride = view.get("byteStride", width * dtype.itemsize)
        blob = self.buffers[view["buffer"]]
        rows = [np.frombuffer(blob, dtype, width, start + i * stride) for i in range(a["count"])]
        out = np.array(rows, dtype=np.float64)
        if a.get("normalized"):
            out = np.maximum(out / {1: 255.0, 2: 65535.0}[dtype.itemsize], -1.0)
        return out

    def parents(self) -> dict[int, int]:
        return {c: i for i, n in enumerate(self.doc["nodes"]) for c in n.get("children", [])}

    def local(self, i: int, t: float, animation: int | None = 0) -> np.ndarray:
        node = self.doc["nodes"][i]
        if "matrix" in node:
            return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T
        trs = {"translation": np.array(node.get("translation", [0, 0, 0]), float),
               "rotation": np.array(node.get("rotation", [0, 0, 0, 1]), float),
               "scale": np.array(node.get("scale", [1, 1, 1]), float)}
        if animation is not None and self.doc.get("animations"):
            anim = self.doc["animations"][animation]
            for channel in anim["channels"]:
                if channel["target"]["node"] == i:
                    sampler = anim["samplers"][channel["sampler"]]
                    path = channel["target"]["path"]
                    trs[path] = self.sample(sampler, t, path == "rotation")
        m = np.eye(4)
        m[:3, :3] = Rotation.from_quat(trs["rotation"]).as_matrix() * trs["scale"]
        m[:3, 3] = trs["translation"]
        return m

    def sample(self, sampler: dict, t: float, rotation: bool) -> np.ndarray:
        times = self.read(sampler["input"])[:, 0]
        out = self.read(sampler["output"])
        mode = sampler.get("interpolation", "LINEAR")
        if mode == "CUBICSPLINE":
            inn, val, outt = out[0::3], out[1::3], out[2::3]
        else:
            val = out
        if t <= times[0]:
            return val[0]
        if t >= times[-1]:
            return val[-1]
        k = int(np.flatnonzero(times <= t)[-1])
        td = times[k + 1] - times[k]
        s = (t - times[k]) / td
        if mode == "STEP":
            return val[k]
        if mode == "LINEAR":
            if rotation:
                return Slerp([0, 1], Rotation.from_quat(val[k:k + 2]))([s]).as_quat()[0]
            return (1 - s) * val[k] + s * val[k + 1]
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        p = h00 * val[k] + h10 * td * outt[k] + h01 * val[k + 1] + h11 * td * inn[k + 1]
        return p / np.linalg.norm(p) if rotation else p

    def world(self, i: int, t: float, animation: int | None = 0) -> np.ndarray:
        parents = self.parents()
        m = self.local(i, t, animation)
        while i in parents:
            i = parents[i]
            m = self.local(i, t, animation) @ m
        return m

    def skinned(self, mesh_node: int, t: float, animation: int | None = 0) -> np.ndarray:
        """World positions (V, 3) of the first primitive of a skinned mesh node: the sum over
        influences of w * world(joint) @ inverseBind @ p (the mesh node's own transform is
        ignored, as the specification says)."""
        node = self.doc["nodes"][mesh_node]
        skin = self.doc["skins"][node["skin"]]
        primitive = self.doc["meshes"][node["mesh"]]["primitives"][0]
        p = self.read(primitive["attributes"]["POSITION"])
        ibm = self.read(skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1)
        joints = [self.world(j, t, animation) @ ibm[k] for k, j in enumerate(skin["joints"])]
        out = np.zeros((len(p), 3))
        for n in range(2):
            if f"JOINTS_{n}" not in primitive["attributes"]:
                break
            js = self.read(primitive["attributes"][f"JOINTS_{n}"]).astype(int)
            ws = self.read(primitive["attributes"][f"WEIGHTS_{n}"])
            for v in range(len(p)):
                for c in range(4):
                    if ws[v, c]:
                        out[v] += ws[v, c] * (joints[js[v, c]] @ np.append(p[v], 1.0))[:3]
        return out
