# Submodules (fpha, ho3d, obman, dexycb, h2o, geom, metrics, model) are written as classes of static methods: a
# pure-Rust module ships one stub file.
"""hope-rs from Python: the toolkit of HOPE-Net (Doosti et al., CVPR 2020) as numpy.

Units: FPHA in mm and pixels of the 1920×1080 colour image; HO-3D and ObMan metas in metres
(OpenGL camera frame) as stored. Keypoints are in HOPE order: 21 hand joints (wrist, then
thumb..little, MCP→TIP), then 8 box corners in binary order.
"""
from os import PathLike
from typing import Any, Optional, Sequence, Union

import numpy as np
import numpy.typing as npt

__version__: str

class UnsafePickleError(ValueError):
    """A pickle names a global outside the allow-list (it would run code in pickle.load)."""

def load_pickle(source: Union[str, PathLike, bytes], encoding: str = "bytes") -> Any:
    """Decodes a pickle without executing anything: containers, numbers, strings, bytes, None,
    numpy arrays (dtype, shape, byte and memory order kept) and numpy scalars. A refused global
    raises UnsafePickleError naming it; a truncated or lying file, ValueError with the offset.
    encoding="latin1" decodes Python 2 strings to str (Python 3 bytes stay bytes), as pickle.load."""

class fpha:
    @staticmethod
    def check(root: Union[str, PathLike]) -> dict:
        """Validates an FPHA tree as `cargo xtask check fpha`: "ok", "errors" (file:line: what),
        counts per (subject, action), missing poses/skeleton lines, bone lengths (mm), "text"."""
    @staticmethod
    def prepare(
        root: Union[str, PathLike],
        out: Union[str, PathLike],
        obb: str = "pca",
        split: str = "hope",
        strict: bool = False,
        exact: bool = False,
    ) -> dict:
        """`cargo xtask prepare fpha`: writes images-/points2d- (px)/points3d-{train,val,test}.npy
        (mm, colour camera; N×29 = 21 joints + 8 corners) and summary.json into `out`; returns the
        summary. obb "pca" | "min-volume" | "min-volume-exact" | "aabb"; split "hope" | "action" |
        "cross-subject". ValueError when every frame of a split was refused (files written)."""

class ho3d:
    @staticmethod
    def load_meta(source: Union[str, PathLike, bytes]) -> dict:
        """An HO-3D meta pickle, checked, as pickle.load(f, encoding="latin1") gives it."""
    @staticmethod
    def check(root: Union[str, PathLike], models: Optional[Union[str, PathLike]] = None) -> dict:
        """Validates an HO-3D tree as `cargo xtask check ho3d`: "ok", "errors", per-sequence
        counts, corner consistency (m); with the YCB `models` folder, rest corners vs models."""
    @staticmethod
    def prepare(root: Union[str, PathLike], out: Union[str, PathLike], strict: bool = False) -> dict:
        """`cargo xtask prepare ho3d` (the official make_data.py's arrays, metres, float32 where the
        metas are, plus wrist_only-{part}.npy and summary.json); returns the summary."""

class obman:
    @staticmethod
    def load_meta(source: Union[str, PathLike, bytes]) -> dict:
        """An ObMan meta pickle, checked (coords_3d 21×3, affine_transform 4×4, obj_path)."""
    @staticmethod
    def check(root: Union[str, PathLike], shapenet: Optional[Union[str, PathLike]] = None) -> dict:
        """Validates an ObMan tree as `cargo xtask check obman`: "ok", "errors", "frames" per part;
        with `shapenet`, the frames whose model is missing."""
    @staticmethod
    def prepare(
        root: Union[str, PathLike],
        shapenet: Union[str, PathLike],
        out: Union[str, PathLike],
        obb: str = "pca",
        strict: bool = False,
    ) -> dict:
        """`cargo xtask prepare obman` with the models of the local ShapeNetCore.v2 folder
        `shapenet`: the .npy files (metres, px) and summary.json in `out`; returns the summary."""

class dexycb:
    @staticmethod
    def check(root: Union[str, PathLike], split: str = "s0") -> dict:
        """Validates a DexYCB tree for a setup as `cargo xtask check dexycb`: "ok", "errors",
        "missing_color", "missing_models", per-part counts (frames, unlabelled, left hands)."""
    @staticmethod
    def prepare(
        root: Union[str, PathLike],
        out: Union[str, PathLike],
        split: str = "s0",
        parts: Sequence[str] = ("train", "val", "test"),
        obb: str = "pca",
        mirror_left: bool = False,
        strict: bool = False,
    ) -> dict:
        """`cargo xtask prepare dexycb`: the toolkit's setup s0–s3 in its dataset order, the .npy
        files (metres, px) plus hands- and dataset_index-{part}.npy and summary.json; returns the
        summary (unlabelled frames left out and counted)."""

class h2o:
    @staticmethod
    def check(root: Union[str, PathLike], cam: int = 4) -> dict:
        """Validates an H2O tree as `cargo xtask check h2o`: "ok", "errors", "missing_rgb",
        per-part counts (listed, unannotated hands, no object)."""
    @staticmethod
    def prepare(
        root: Union[str, PathLike],
        out: Union[str, PathLike],
        cam: int = 4,
        hand: str = "right",
        parts: Sequence[str] = ("train", "val", "test"),
        strict: bool = False,
    ) -> dict:
        """`cargo xtask prepare h2o`: the pose lists' frames of camera `cam`, a hand's joints and
        the obj_pose corners (metres, px); hand "both" adds 50-node -both- files. Returns the
        summary."""

class geom:
    @staticmethod
    def obb(points: npt.ArrayLike, method: str = "pca") -> npt.NDArray[np.float64]:
        """(N, 3) → (8, 3) box corners; method "pca" | "min-volume" | "min-volume-exact" | "aabb"."""
    @staticmethod
    def corners(
        mesh_path: Union[str, PathLike], scale: float = 1.0, method: str = "pca"
    ) -> npt.NDArray[np.float64]:
        """(8, 3) box corners of a PLY/OBJ model's vertices × scale."""
    @staticmethod
    def project(points: npt.ArrayLike, K: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """(N, 3) camera-frame points (OpenCV, z > 0) → (N, 2) pixels with the 3×3 K."""
    @staticmethod
    def transform(points: npt.ArrayLike, R: npt.ArrayLike, t: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """R·p + t for (N, 3) points; R a rotation."""

class metrics:
    @staticmethod
    def mpjpe(pred: npt.ArrayLike, gt: npt.ArrayLike, align: str = "none") -> float:
        """Mean per-keypoint error of (N, K, D) arrays; align "none" | "root" | "procrustes" | "scale-trans"."""
    @staticmethod
    def pck(
        pred: npt.ArrayLike, gt: npt.ArrayLike, thresholds: npt.ArrayLike, align: str = "none"
    ) -> npt.NDArray[np.float64]:
        """Fraction of keypoints with error ≤ each threshold (per keypoint, then averaged)."""
    @staticmethod
    def auc(curve: npt.ArrayLike, thresholds: npt.ArrayLike) -> float:
        """Trapezoid area under a PCK curve / threshold range."""
    @staticmethod
    def pcp(
        pred: npt.ArrayLike,
        gt: npt.ArrayLike,
        max: float = 50.0,
        steps: int = 100,
        min: float = 0.0,
        align: str = "none",
    ) -> dict:
        """{"thresholds", "fraction", "auc", "pose_errors"}: poses with mean error < t."""
    @staticmethod
    def score(
        pred: npt.ArrayLike, gt: npt.ArrayLike, align: str = "none", units: str = "mm", wrist_only: bool = False
    ) -> dict:
        """The dict `cargo xtask score` prints, for (N, 21|29, 3) arrays."""

class model:
    class Predictor:
        """A checkpoint (official PyTorch state_dict or hope-rs Burnpack) for CPU inference."""
        model: str
        image_size: int
        def __init__(
            self,
            checkpoint: Union[str, PathLike],
            model: str = "hopenet",
            encoder: str = "resnet50",
            batch: int = 16,
            image_size: Union[int, None] = None,
        ) -> None: ...
        def predict_points2d(self, x: npt.ArrayLike) -> npt.NDArray[np.float64]:
            """(N, 29, 2) pixels → (N, 29, 3)."""
        def predict_images(self, images: npt.NDArray[np.uint8]) -> dict:
            """(N, H, W, 3) uint8 RGB → {"points2d_init", "points2d": (N, 29, 2), "points3d": (N, 29, 3)}."""
