"""A transform buffer with tf2's semantics, for reading bags: a tree of frames, each edge
``parent → child`` either static (``/tf_static``: the newest message wins) or timed (``/tf``: a
history of stamped poses), looked up along the tree between any two frames.

A timed edge is looked up at a stamp the way ``tf2::BufferCore::lookupTransform`` does: an
exact stamp gives that sample; between two samples the translation is interpolated linearly and
the rotation by slerp; past the newest sample the newest is used when it is at most ``max_age``
older (tf2 itself refuses to extrapolate; a robot that looks up ``Time(0)``, the latest, does
this), otherwise the lookup fails with a :class:`TfError` naming the edge and how old its newest
sample is. Before the first sample it fails.

The buffer only holds what was added to it: a bag reader adds messages in the order they were
logged, so a lookup sees what the robot had received by then.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from jarvis_mj.ros.messages import BagError, matrix_from_transform, ns_from_stamp, quat_xyzw

__all__ = ["TfBuffer", "TfError"]


class TfError(BagError):
    """A transform is not known at the stamp asked for; the message names the frames."""


@dataclass
class _Edge:
    parent: str
    static: bool
    stamps: list[int] = field(default_factory=list)  # ns, ascending (timed edges)
    translations: list[np.ndarray] = field(default_factory=list)
    quats: list[np.ndarray] = field(default_factory=list)  # (x, y, z, w)
    matrix: np.ndarray | None = None  # the static edge's parent_from_child


def _matrix(t: np.ndarray, q: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(q).as_matrix()
    m[:3, 3] = t
    return m


def _inverse(m: np.ndarray) -> np.ndarray:
    """The inverse of a rigid (4, 4) transform."""
    inv = np.eye(4)
    inv[:3, :3] = m[:3, :3].T
    inv[:3, 3] = -(m[:3, :3].T @ m[:3, 3])
    return inv


class TfBuffer:
    """Frames and the transforms between them (see the module docstring).

    Args:
        max_history: timed samples kept per edge (oldest dropped first).
    """

    def __init__(self, max_history: int = 10_000) -> None:
        self._edges: dict[str, _Edge] = {}
        self.max_history = int(max_history)

    @property
    def frames(self) -> set[str]:
        """Every frame named so far (parents and children)."""
        return set(self._edges) | {e.parent for e in self._edges.values()}

    def add(self, message: Any, static: bool) -> None:
        """Add every transform of a ``tf2_msgs/TFMessage`` (``static``: from ``/tf_static``)."""
        for ts in message.transforms:
            self.add_transform(
                str(ts.header.frame_id), str(ts.child_frame_id), ts.transform,
                ns_from_stamp(ts.header.stamp), static,
            )  # fmt: skip

    def add_transform(
        self, parent: str, child: str, transform: Any, stamp_ns: int, static: bool
    ) -> None:
        """Add one ``geometry_msgs/Transform`` of ``child`` in ``parent``."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        if not parent or not child or parent == child:
            raise TfError(
                f"a transform needs two different frame names; got {parent!r} -> {child!r}"
            )
        edge = self._edges.get(child)
        if edge is None or edge.static != static or edge.parent != parent:
            if child in self._chain(parent):
                raise TfError(f"{parent!r} -> {child!r} would close a loop in the TF tree")
            edge = self._edges[child] = _Edge(parent=parent, static=static)
        t = np.array([transform.translation.x, transform.translation.y, transform.translation.z])
        if static:
            edge.matrix = matrix_from_transform(transform)
            return
        q = quat_xyzw(transform)
        i = bisect.bisect_right(edge.stamps, stamp_ns)
        if i and edge.stamps[i - 1] == stamp_ns:  # the same stamp again: the newer wins
            edge.translations[i - 1], edge.quats[i - 1] = t, q
            return
        edge.stamps.insert(i, stamp_ns)
        edge.translations.insert(i, t)
        edge.quats.insert(i, q)
        if len(edge.stamps) > self.max_history:
            del edge.stamps[0], edge.translations[0], edge.quats[0]

    def _chain(self, frame: str) -> list[str]:
        """``frame`` and its ancestors up to the root."""
        chain = [frame]
        while chain[-1] in self._edges and len(chain) <= len(self._edges):
            chain.append(self._edges[chain[-1]].parent)
        return chain

    def _edge_at(self, child: str, stamp_ns: int, max_age_ns: int) -> np.ndarray:
        edge = self._edges[child]
        if edge.static:
            assert edge.matrix is not None
            return edge.matrix
        stamps = edge.stamps
        i = bisect.bisect_left(stamps, stamp_ns)
        if i < len(stamps) and stamps[i] == stamp_ns:
            return _matrix(edge.translations[i], edge.quats[i])
        if i == 0:
            raise TfError(
                f"{edge.parent} -> {child}: no transform at or before {stamp_ns * 1e-9:.3f} s "
                f"(the first is at {stamps[0] * 1e-9:.3f} s)"
            )
        if i == len(stamps):
            age = stamp_ns - stamps[-1]
            if age > max_age_ns:
                raise TfError(
                    f"{edge.parent} -> {child}: the newest transform is {age * 1e-9:.3f} s older "
                    f"than {stamp_ns * 1e-9:.3f} s (accepted: at most {max_age_ns * 1e-9:.3f} s)"
                )
            return _matrix(edge.translations[-1], edge.quats[-1])
        t0, t1 = stamps[i - 1], stamps[i]
        a = (stamp_ns - t0) / (t1 - t0)
        trans = (1.0 - a) * edge.translations[i - 1] + a * edge.translations[i]
        rot = Slerp([0.0, 1.0], Rotation.from_quat([edge.quats[i - 1], edge.quats[i]]))([a])
        m = np.eye(4)
        m[:3, :3] = rot.as_matrix()[0]
        m[:3, 3] = trans
        return m

    def lookup(self, target: str, source: str, stamp_ns: int, max_age_ns: int = 0) -> np.ndarray:
        """(4, 4) ``target_from_source`` at ``stamp_ns`` (see the module docstring)."""
        target, source = target.lstrip("/"), source.lstrip("/")
        up_s, up_t = self._chain(source), self._chain(target)
        common = next((f for f in up_s if f in set(up_t)), None)
        if common is None:
            known = sorted(self.frames)
            raise TfError(
                f"no TF path from {source!r} to {target!r} "
                f"(frames seen: {', '.join(known) if known else 'none'})"
            )
        root_from_source = np.eye(4)
        for child in up_s[: up_s.index(common)]:
            root_from_source = self._edge_at(child, stamp_ns, max_age_ns) @ root_from_source
        root_from_target = np.eye(4)
        for child in up_t[: up_t.index(common)]:
            root_from_target = self._edge_at(child, stamp_ns, max_age_ns) @ root_from_target
        return _inverse(root_from_target) @ root_from_source

    def bracket(self, child: str, stamp_ns: int) -> tuple[int | None, int | None]:
        """The stamps of the timed edge into ``child``'s samples at or before ``stamp_ns`` and
        after it (None where there is none, or for a static or unknown edge)."""
        edge = self._edges.get(child.lstrip("/"))
        if edge is None or edge.static:
            return None, None
        i = bisect.bisect_right(edge.stamps, stamp_ns)
        before = edge.stamps[i - 1] if i else None
        after = edge.stamps[i] if i < len(edge.stamps) else None
        return before, after

    def newest_stamp(self, child: str) -> int | None:
        """The newest sample's stamp of the timed edge into ``child`` (None: static or absent)."""
        edge = self._edges.get(child.lstrip("/"))
        if edge is None or edge.static or not edge.stamps:
            return None
        return edge.stamps[-1]
