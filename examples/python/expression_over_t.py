"""The expression weights over t: the six blendshape weights of both fits, interpolated, and the
weights recovered from each in-between mesh by least squares on the model's blendshapes.

    python3 examples/python/expression_over_t.py [A B] [-o expression.png]

The in-between mesh is (1 - t) a + t b; with one shared identity its difference from the
identity's neutral face is a mix of blendshapes (plus the landmark refinement, which the
blendshapes cannot express: the recovered weights differ from the fits' by that much).
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import facetween as ft
from _photos import parse

args = parse(__doc__, "expression_over_t.png")
pipe = ft.Pipeline()
model = pipe.model
pair = pipe.prepare(args.a, args.b)
ea, eb = (p.fit.expression for p in pair.photos)
identity = pair.photos[0].identity
neutral = model.mean + np.tensordot(identity * np.sqrt(model.eigenvalues), model.identity_basis, 1)
shapes = model.blendshapes.reshape(len(model.expression_names), -1).T  # (3V, E)

ts = np.linspace(0.0, 1.0, 21)
frame = pair.frame(0.0, texture=False)
recovered = []
for t in ts:
    pair.frame(float(t), out=frame, texture=False)  # refilled in place: no allocation per frame
    skin = frame.vertices[: model.vertex_count]  # the model's rows; the eyes' and mouth's follow
    weights, *_ = np.linalg.lstsq(shapes, (skin - neutral).ravel(), rcond=None)
    recovered.append(weights)
recovered = np.array(recovered)

fig, ax = plt.subplots(figsize=(7, 4))
for j, name in enumerate(model.expression_names):
    line, = ax.plot(ts, (1 - ts) * ea[j] + ts * eb[j], label=name)
    ax.plot(ts, recovered[:, j], "--", color=line.get_color())
ax.set_xlabel("t")
ax.set_ylabel("blendshape weight")
ax.set_title("fits interpolated (solid), recovered from the mesh (dashed)")
ax.legend(fontsize=8)
fig.tight_layout()
args.out.parent.mkdir(parents=True, exist_ok=True)
fig.savefig(args.out, dpi=100)
print(f"wrote {args.out}: happiness {ea[3]:.2f} -> {eb[3]:.2f}")
