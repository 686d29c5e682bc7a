# Type stubs of the package facetween (its native module facetween._facetween), for editors and
# type checkers. Shapes: V vertices, F triangles, S texture size, K identity and E expression
# coefficients.
import os
from typing import Any, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str
git_revision: str

PathLike = Union[str, os.PathLike[str]]
ImageLike = Union[PathLike, npt.NDArray[np.uint8]]
ViewLike = Union[str, float, Tuple[float, float]]

class Error(Exception):
    exit_code: int

class InternalError(Error): ...
class UsageError(Error, ValueError): ...
class InputError(Error): ...
class NoFaceError(Error): ...
class ModelError(Error): ...
class OutputError(Error): ...

def read_image(path: PathLike) -> npt.NDArray[np.uint8]: ...
def morph(a: ImageLike, b: ImageLike, out: PathLike, *, model_dir: PathLike | None = ...,
          identity: str = ..., texture_size: int = ..., identity_prior: float = ...,
          refine: bool = ..., frames: int = ..., fps: int = ..., size: int = ...,
          views: Sequence[ViewLike] | ViewLike = ..., easing: str = ..., ping_pong: bool = ...,
          sheet_frames: int = ..., video: bool = ..., gif: bool = ..., glb: bool = ...,
          meshes: bool = ..., force: bool = ..., light: bool = ..., transfer: str = ...,
          eyes: bool = ..., mouth: bool = ..., shading: str = ..., camera: str = ...,
          focal_mm: float = ..., photo: str = ...) -> MorphResult: ...

class Model:
    def __init__(self, model_dir: PathLike | None = None) -> None: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def faces(self) -> npt.NDArray[np.int32]: ...  # (F, 3)
    @property
    def uvs(self) -> npt.NDArray[np.float32]: ...  # (V, 2)
    @property
    def mean(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def identity_basis(self) -> npt.NDArray[np.float32]: ...  # (K, V, 3)
    @property
    def eigenvalues(self) -> npt.NDArray[np.float32]: ...  # (K,)
    @property
    def blendshapes(self) -> npt.NDArray[np.float32]: ...  # (E, V, 3)
    @property
    def landmark_vertices(self) -> npt.NDArray[np.int32]: ...  # (N, 2): ibug index, vertex
    @property
    def mouth_cap(self) -> npt.NDArray[np.int32]: ...
    @property
    def identity_count(self) -> int: ...
    @property
    def expression_names(self) -> list[str]: ...
    @property
    def dir(self) -> os.PathLike[str]: ...

class Face:
    @property
    def points(self) -> npt.NDArray[np.float32]: ...  # (68, 2)
    @property
    def box(self) -> Tuple[float, float, float, float]: ...
    @property
    def score(self) -> float: ...

class PhotoFit:
    @property
    def pose(self) -> dict[str, float]: ...
    @property
    def expression(self) -> npt.NDArray[np.float32]: ...  # (E,)
    @property
    def vertices(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def normals(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def model_vertices(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def camera_rotation(self) -> npt.NDArray[np.float32]: ...  # (3, 3)
    @property
    def camera_translation(self) -> Tuple[float, float]: ...
    @property
    def camera_scale(self) -> float: ...
    @property
    def camera_model(self) -> str: ...  # 'orthographic' or 'perspective'
    @property
    def focal_px(self) -> float: ...
    @property
    def distance(self) -> float: ...
    def project(self, points: npt.ArrayLike) -> npt.NDArray[np.float32]: ...  # (N, 3)
    @property
    def landmarks(self) -> npt.NDArray[np.float32]: ...  # (68, 2)
    @property
    def projected_landmarks(self) -> npt.NDArray[np.float32]: ...  # (68, 2), NaN rows
    @property
    def landmark_error_px(self) -> float: ...
    @property
    def nme(self) -> float: ...
    @property
    def nme_model(self) -> float: ...

class Fit:
    @property
    def identity(self) -> npt.NDArray[np.float32]: ...  # (K,)
    @property
    def photos(self) -> list[PhotoFit]: ...
    @property
    def names(self) -> list[str]: ...
    @property
    def faces_found(self) -> list[int]: ...
    @property
    def iterations(self) -> int: ...

class Photo:
    @property
    def name(self) -> str: ...
    @property
    def image(self) -> npt.NDArray[np.uint8]: ...  # (H, W, 3)
    @property
    def faces_found(self) -> int: ...
    @property
    def landmarks(self) -> npt.NDArray[np.float32]: ...  # (68, 2)
    @property
    def uv_landmarks(self) -> npt.NDArray[np.float32]: ...  # (68, 2)
    @property
    def identity(self) -> npt.NDArray[np.float32]: ...  # (K,)
    @property
    def fit(self) -> PhotoFit: ...

class Frame:
    @property
    def t(self) -> float: ...
    @property
    def vertices(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def normals(self) -> npt.NDArray[np.float32]: ...  # (V, 3)
    @property
    def texture(self) -> npt.NDArray[np.uint8] | None: ...  # (S, S, 3)

class MorphResult:
    @property
    def out(self) -> os.PathLike[str]: ...
    @property
    def files(self) -> list[str]: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def nme(self) -> Tuple[float, float]: ...
    @property
    def nme_model(self) -> Tuple[float, float]: ...
    @property
    def coverage(self) -> float: ...
    @property
    def timings(self) -> dict[str, float]: ...

class Pair:
    def frame(self, t: float, *, out: Frame | None = None, texture: bool = True) -> Frame: ...
    def render(self, t: float = 0.5, *, view: ViewLike = "front", size: int = 512,
               samples: int = 4, shading: str | None = None,
               photo: str = "a") -> npt.NDArray[np.uint8]: ...
    def write(self, out: PathLike, *, frames: int = ..., fps: int = ..., size: int = ...,
              views: Sequence[ViewLike] | ViewLike = ..., easing: str = ...,
              ping_pong: bool = ..., sheet_frames: int = ..., video: bool = ..., gif: bool = ...,
              glb: bool = ..., meshes: bool = ..., force: bool = ...,
              shading: str = ..., photo: str = ...) -> MorphResult: ...
    @property
    def photos(self) -> list[Photo]: ...
    @property
    def vertices_a(self) -> npt.NDArray[np.float32]: ...
    @property
    def vertices_b(self) -> npt.NDArray[np.float32]: ...
    @property
    def triangles(self) -> npt.NDArray[np.int32]: ...
    @property
    def mouth_cap(self) -> npt.NDArray[np.int32]: ...
    @property
    def uvs(self) -> npt.NDArray[np.float32]: ...
    @property
    def texture_a(self) -> npt.NDArray[np.uint8]: ...
    @property
    def texture_b(self) -> npt.NDArray[np.uint8]: ...
    @property
    def identity_mode(self) -> str: ...
    @property
    def coverage(self) -> float: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def timings(self) -> dict[str, float]: ...
    @property
    def vertex_count(self) -> int: ...
    @property
    def parts(self) -> list[dict[str, Any]]: ...
    @property
    def drawn_triangles(self) -> npt.NDArray[np.int32]: ...  # (D, 3), a copy

class Pipeline:
    def __init__(self, model_dir: PathLike | None = None) -> None: ...
    @property
    def model(self) -> Model: ...
    def landmarks(self, image: ImageLike, *, upsample: int = 0) -> list[Face]: ...
    def fit(self, photos: Sequence[ImageLike], *, landmarks: Sequence[Any] | None = None,
            identity_prior: float = 2.0, refine: bool = True, max_iterations: int = 30,
            camera: str = "auto", focal_mm: float = 0.0) -> Fit: ...
    def prepare(self, a: ImageLike, b: ImageLike, *, identity: str = "shared",
                texture_size: int = 1024, identity_prior: float = 2.0,
                refine: bool = True, light: bool = True, transfer: str = "auto",
                eyes: bool = True, mouth: bool = True, camera: str = "auto",
                focal_mm: float = 0.0) -> Pair: ...
    def morph(self, a: ImageLike, b: ImageLike, out: PathLike, *, identity: str = ...,
              texture_size: int = ..., identity_prior: float = ..., refine: bool = ...,
              frames: int = ..., fps: int = ..., size: int = ...,
              views: Sequence[ViewLike] | ViewLike = ..., easing: str = ...,
              ping_pong: bool = ..., sheet_frames: int = ..., video: bool = ..., gif: bool = ...,
              glb: bool = ..., meshes: bool = ..., force: bool = ..., light: bool = ...,
              transfer: str = ..., eyes: bool = ..., mouth: bool = ...,
              shading: str = ..., camera: str = ..., focal_mm: float = ...,
              photo: str = ...) -> MorphResult: ...
