"""Exports the frames of a morph to a numpy .npz: vertices and normals (N, V, 3), the
topology, uvs and the morphed textures (N, S, S, 3) at N values of t.

    python3 examples/python/export_npz.py [A B] [-o frames.npz]
    python3 -c "import numpy as np; f = np.load('frames.npz'); print(f['vertices'].shape)"
"""

import numpy as np

import facetween as ft
from _photos import parse

args = parse(__doc__, "frames.npz")
pair = ft.Pipeline().prepare(args.a, args.b, texture_size=256)
ts = np.linspace(0.0, 1.0, 11, dtype=np.float32)
frame = pair.frame(0.0)
size = frame.texture.shape[0]
vertices = np.empty((len(ts), pair.vertex_count, 3), np.float32)
normals = np.empty_like(vertices)
textures = np.empty((len(ts), size, size, 3), np.uint8)
for i, t in enumerate(ts):
    pair.frame(float(t), out=frame)  # the frame's buffers, refilled in place
    vertices[i], normals[i], textures[i] = frame.vertices, frame.normals, frame.texture
args.out.parent.mkdir(parents=True, exist_ok=True)
np.savez(args.out, t=ts, vertices=vertices, normals=normals, textures=textures,
         triangles=pair.drawn_triangles, uvs=pair.uvs)
print(f"wrote {args.out}: {len(ts)} frames of {pair.vertex_count} vertices, textures {size}")
