"""The robot's geometry as the self-filter tests it: :class:`Primitives`, one row per inflated
sphere, capsule, cylinder or box in world (:data:`PRIMITIVE_KINDS`), and their check."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from jarvis_mj.errors import ConfigError
from perception import Box

__all__ = ["PRIMITIVE_KINDS", "Primitives", "check_primitives"]

PRIMITIVE_KINDS = ("sphere", "capsule", "cylinder", "box")
_KIND_CODE = {name: i for i, name in enumerate(PRIMITIVE_KINDS)}


@dataclass(frozen=True, eq=False)
class Primitives:
    """Robot geometry in world, one row per primitive.

    Attributes:
        kind: (K,) int32 codes into :data:`PRIMITIVE_KINDS`.
        center: (K, 3) centre in world [m].
        rotation: (K, 3, 3) primitive frame in world (columns are its axes).
        size: (K, 3) sphere (r, -, -), capsule/cylinder (r, half-length, -), box (half x, y, z)
            [m], already inflated by ``margin_m``.
        radius: (K,) bounding-sphere radius [m] (inflated).
        geom: (K,) int geom ids in the robot's model (for diagnostics).
        margin_m: the inflation [m].
    """

    kind: np.ndarray
    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    radius: np.ndarray
    geom: np.ndarray
    margin_m: float

    def __post_init__(self) -> None:
        check_primitives(self)

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def near_box(self, box: Box) -> np.ndarray:
        """(K,) bool: the primitives whose bounding sphere meets the axis-aligned ``box``."""
        gap = np.maximum(np.abs(self.center - box.center) - box.half_size, 0.0)
        return np.einsum("ij,ij->i", gap, gap) <= self.radius**2


def check_primitives(p: object) -> None:
    """Raise ConfigError naming the field unless ``p`` is a well-formed :class:`Primitives`."""
    if not isinstance(p, Primitives):
        raise ConfigError(f"primitives must be a Primitives; got {type(p).__name__}")
    kind = p.kind
    if not isinstance(kind, np.ndarray) or kind.ndim != 1 or kind.dtype != np.int32:
        raise ConfigError(
            f"primitives.kind must be a (K,) int32 array; got "
            f"{getattr(kind, 'shape', None)} {getattr(kind, 'dtype', type(kind).__name__)}"
        )
    k = kind.shape[0]
    if k and (kind.min() < 0 or kind.max() >= len(PRIMITIVE_KINDS)):
        raise ConfigError(
            f"primitives.kind must hold codes 0..{len(PRIMITIVE_KINDS) - 1} "
            f"({', '.join(PRIMITIVE_KINDS)}); got {sorted(set(kind.tolist()))}"
        )
    for name, shape in (
        ("center", (k, 3)),
        ("rotation", (k, 3, 3)),
        ("size", (k, 3)),
        ("radius", (k,)),
    ):
        arr = getattr(p, name)
        if not (
            isinstance(arr, np.ndarray)
            and arr.dtype == np.float64
            and arr.shape == shape
            and bool(np.all(np.isfinite(arr)))
        ):
            raise ConfigError(
                f"primitives.{name} must be a finite {shape} float64 array (K = {k} "
                f"primitives); got {getattr(arr, 'shape', None)} "
                f"{getattr(arr, 'dtype', type(arr).__name__)}"
            )
    if k and (p.size.min() < 0 or p.radius.min() < 0):
        raise ConfigError("primitives.size and primitives.radius must be >= 0 [m]")
    margin = p.margin_m
    if isinstance(margin, bool) or not isinstance(margin, int | float) or not 0 <= margin < 0.2:
        raise ConfigError(f"primitives.margin_m must be a number in [0, 0.2) [m]; got {margin!r}")


def _trusted_primitives(**fields: object) -> Primitives:
    """A :class:`Primitives` built by :mod:`jarvis_mj.robot.self_filter` from the robot's model
    or from checked primitives' rows (well-formed by construction): the per-frame path skips
    the input check."""
    p = object.__new__(Primitives)
    for k, v in fields.items():
        object.__setattr__(p, k, v)
    return p
