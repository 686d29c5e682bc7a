"""facetween: two photos of one person -> a textured 3D face morph, from Python.

The C++ library's staged pipeline over numpy arrays::

    import facetween as ft
    pipe = ft.Pipeline()                      # loads the landmark predictor and the model once
    faces = pipe.landmarks("a.jpg")           # [Face], largest first: .points (68, 2), .box
    fit = pipe.fit(["a.jpg", "b.jpg"])        # one identity (63,), a PhotoFit per photo
    pair = pipe.prepare("a.jpg", "b.jpg")     # landmarks, joint fit, fused textures, in memory
    f = pair.frame(0.5)                       # f.vertices (V, 3) float32, f.normals, f.texture
    img = pair.render(0.5, view="side", size=512)   # (512, 512, 3) uint8
    pair.write("out/")                        # the output folder of `facetween morph`
    ft.morph("a.jpg", "b.jpg", "out2/")       # the command line's main job in one call

Photos are paths or uint8 arrays (H x W x 3 RGB, or H x W grey). Long calls release the GIL
(threads run jobs side by side) and Ctrl-C stops them at their next check point with
KeyboardInterrupt, leaving no half-written output. Errors are facetween.Error subclasses that
mirror the command line's exit codes: UsageError (2), InputError (3), NoFaceError (4),
ModelError (5), OutputError (6), InternalError (1).
"""

from ._facetween import (
    Error,
    Face,
    Fit,
    Frame,
    InputError,
    InternalError,
    Model,
    ModelError,
    MorphResult,
    NoFaceError,
    OutputError,
    Pair,
    Photo,
    PhotoFit,
    Pipeline,
    UsageError,
    __version__,
    git_revision,
    read_image,
)

__all__ = [
    "Error", "Face", "Fit", "Frame", "InputError", "InternalError", "Model", "ModelError",
    "MorphResult", "NoFaceError", "OutputError", "Pair", "Photo", "PhotoFit", "Pipeline",
    "UsageError", "__version__", "git_revision", "morph", "read_image",
]


def morph(a, b, out, *, model_dir=None, **options):
    """The command line's main job, ``facetween morph A B -o OUT``, in one call.

    a, b: photos (paths or arrays); out: the output folder; model_dir: the model folder (None:
    the command line's lookup); options: those of Pipeline.prepare() and Pair.write(). Loads a
    Pipeline for the call: reuse a Pipeline (Pipeline.morph) for several jobs. Returns a
    MorphResult.
    """
    return Pipeline(model_dir).morph(a, b, out, **options)
