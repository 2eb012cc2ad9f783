"""Physical reasoning for one mapped object: parts, joints, materials, mass.

Per key frame: part masks -> visual prompt -> reasoner answer -> 3D joints. Across key
frames: parts matched in 3D, joints aggregated; then the material field gives the mass.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable

import numpy as np

from ..interfaces import PartSegmenter, Reasoner
from ..types import Frame, Material, ObjectNode, PartEdge, PartNode
from .articulation import (
    PartObservation,
    PartTrack,
    aggregate_joint,
    aggregate_materials,
    group_parts,
    lift_joint,
    majority_label,
    object_extent,
    object_frame,
    support_normal,
)
from .drawers import drawer_wall_area
from .material_field import (
    MaterialField,
    mass_range,
    propagate_hidden,
    shell_mass_range,
    split_mass,
    surface_fields,
    visible_part_labels,
    voxel_field,
)
from .params import MassParams
from .perception import TrackedObject
from .visual_prompt import reasoning_view

FALLBACK_MATERIAL = Material("unknown", 1.0e9, 0.3, 1000.0, "placeholder: no material answer")


def reason_object(obj: TrackedObject, frame_of: Callable[[int], Frame], segmenter: PartSegmenter,
                  reasoner: Reasoner, up: np.ndarray, mass: MassParams,
                  log: list[dict[str, object]] | None = None) -> ObjectNode:
    """Build the object's node with its part graph and mass. ``log`` collects the
    reasoner's provenance of every view that fell back (a VLM answer rejected)."""
    object_id = str(obj.id)
    observations: list[PartObservation] = []
    labels: Counter[str] = Counter()
    walls: list[float] = []
    closed: list[bool] = []
    keyframes = sorted(obj.keyframes, key=lambda k: -k.area)
    views = []
    for kf in keyframes:
        frame = frame_of(kf.frame_index)
        part_masks = segmenter.segment(frame, kf.mask)
        views.append((frame, reasoning_view(object_id, obj.label, frame, kf.mask, part_masks,
                                            obj.aabb, up)))
    # the object's own axes from the faces of every key frame, before any is reasoned on
    axes = object_frame([pv for _, view in views for pv in view.parts], up)
    extent = object_extent(obj.gaussians.means if obj.gaussians is not None else None, axes)
    answers = []
    for frame, view in views:
        view.object_axes, view.object_extent = axes, extent
        answer = reasoner.reason(view)
        if log is not None and "fallback" in answer.provenance:
            log.append({"object": object_id, "keyframe": frame.index,
                        **{k: v for k, v in answer.provenance.items()
                           if isinstance(v, (str, int, float, bool)) or v is None}})
        labels[answer.object_label] += 1
        if answer.wall_thickness_m is not None:
            walls.append(float(answer.wall_thickness_m))
            closed.append(answer.closed_shell)
        answers.append(answer)
    for (_, view), answer in zip(views, answers):
        by_index = {a.part_index: a for a in answer.parts}
        for pv in view.parts:
            ans = by_index.get(pv.index)
            if ans is None:
                continue
            pts = pv.points if pv.points is not None else np.zeros((0, 3))
            spins = ans.motion == "revolute" and ans.hinge is None and ans.spin_axis == "normal"
            support = support_normal(view.parts, pv) if spins else None  # knobs only
            joint = lift_joint(pv, ans, obj.aabb, up, support, axes)
            observations.append(PartObservation(pv, ans, joint, pts))
    tracks = group_parts(observations)
    parts = [_part_node(object_id, i, t) for i, t in enumerate(tracks)]
    node = ObjectNode(
        id=object_id,
        label=labels.most_common(1)[0][0] if labels else obj.label,
        aabb=obj.aabb,
        mass_kg=0.0,
        parts=parts,
        part_edges=_part_edges(parts, tracks),
        feature=obj.feature,
        gaussians=obj.gaussians,
        n_detections=obj.n_detections,
        keyframes=[k.frame_index for k in keyframes],
    )
    wall = float(np.median(walls)) if walls and len(walls) * 2 >= len(views) else None
    _assign_mass(node, tracks, views, mass, up, wall, sum(closed) * 2 > len(closed))
    return node


def _part_node(object_id: str, i: int, track: PartTrack) -> PartNode:
    label = majority_label(track)
    candidates = aggregate_materials(track)
    material = candidates[0][0] if candidates else FALLBACK_MATERIAL
    points = np.concatenate([o.points for o in track.observations])
    votes = Counter(o.answer.motion for o in track.observations)
    return PartNode(
        id=f"{object_id}.{i}",
        label=label,
        joint=aggregate_joint(track),
        material=material,
        material_candidates=candidates,
        points=points[:: max(1, len(points) // 4000)],
        confidence=votes.most_common(1)[0][1] / len(track.observations),
    )


def _part_edges(parts: list[PartNode], tracks: list[PartTrack]) -> list[PartEdge]:
    """Handles to the nearest moving part ("handle opens door"); movers to the body."""
    body = next((p for p in parts if p.label == "body"), None)
    movers = [(p, t) for p, t in zip(parts, tracks) if p.joint is not None]
    edges: list[PartEdge] = []
    for part, track in zip(parts, tracks):
        if part.joint is not None and body is not None:
            verb = "rotates about a hinge on" if part.joint.type == "revolute" else "slides in"
            edges.append(PartEdge(part.id, body.id, f"{part.label} {verb} {body.label}"))
        elif part.label in ("handle", "knob") and movers:
            mover, _ = min(movers, key=lambda m: float(np.linalg.norm(m[1].centroid - track.centroid)))
            verb = "opens" if part.label == "handle" else "controls"
            edges.append(PartEdge(part.id, mover.id, f"{part.label} {verb} {mover.label}"))
    return edges


def _assign_mass(node: ObjectNode, tracks: list[PartTrack], views: list, params: MassParams,
                 up: np.ndarray, wall_m: float | None = None, closed: bool = False) -> None:
    """Material field over the object's Gaussians; mass from its occupied voxels, or for
    a shell (``wall_m``: the reasoners' wall thickness) from its surface. Each part gets
    its share of that mass by the same labels: its own seen area x wall x density, a
    drawer's the walls its travel implies behind its front too (``drawers``), a closed
    shell's unseen faces the body's; or for a solid its Gaussians x density."""
    g = node.gaussians
    if g is None or len(g) == 0:
        return
    materials: list[Material] = []
    index: dict[str, int] = {}
    candidates: list[list[tuple[Material, float]]] = []
    part_of_view: dict[int, int] = {}  # id(PartView) -> part index
    for k, (part, track) in enumerate(zip(node.parts, tracks)):
        if part.material.name not in index:
            index[part.material.name] = len(materials)
            materials.append(part.material)
            candidates.append(part.material_candidates)
        for o in track.observations:
            part_of_view[id(o.view)] = k
    if not materials:
        materials, candidates = [FALLBACK_MATERIAL], [[]]
    # each Gaussian's part (a material is its part's): the same visibility and
    # propagation as labelling materials directly, since both follow the part masks
    part_labels = np.full(len(g), -1, dtype=np.int64)
    for frame, view in views:
        masks = [pv.mask for pv in view.parts if id(pv) in part_of_view]
        owners = [part_of_view[id(pv)] for pv in view.parts if id(pv) in part_of_view]
        seen = visible_part_labels(g, frame, masks, owners, params.visibility_tolerance)
        part_labels = np.where(part_labels < 0, seen, part_labels)
    body = next((k for k, p in enumerate(node.parts) if p.label == "body"), 0)
    part_labels = propagate_hidden(g, part_labels, params.knn, body)
    part_mats = [p.material for p in node.parts]
    material_of = np.array([index[m.name] for m in part_mats] or [0], dtype=np.int64)
    labels = material_of[part_labels]
    shell = wall_m is not None and wall_m > 0 and params.model == "auto"
    split = len(node.parts) > 1
    if shell:  # the material field, and the parts' own when the mass is split below
        surface, *by_part = surface_fields(
            g, [(labels, materials)] + ([(part_labels, part_mats)] if split else []),
            params.surface_cell_m)
        if closed:
            surface = surface.closed(node.aabb)
        node.mass_kg = surface.mass_kg(wall_m)
        node.mass_range_kg = shell_mass_range(surface, wall_m, candidates,
                                              tuple(params.thickness_range))
    else:  # solid: the paper's voxel field (only computed where it gives the mass)
        centers, vlabels, vol = voxel_field(g, labels, len(materials), node.aabb,
                                            params.n_voxels)
        field = MaterialField(materials, labels, centers, vlabels, vol)
        node.mass_kg = field.mass_kg
        node.mass_range_kg = mass_range(field, candidates)
    if not node.parts:
        return
    if len(node.parts) == 1:
        node.parts[0].mass_kg = node.mass_kg
        return
    if shell:
        assert wall_m is not None
        seen = by_part[0].mass_kg_each(wall_m)
        boxes = np.array([drawer_wall_area(p, up) * wall_m * p.material.density_kg_m3
                          for p in node.parts])
        masses = split_mass(node.mass_kg, seen + boxes, body, closed)
    else:  # a solid's parts by their Gaussians x density: a handle wins no voxel of N_v
        rho = np.array([m.density_kg_m3 for m in part_mats])
        raw = np.bincount(part_labels, minlength=len(part_mats)) * rho
        masses = split_mass(node.mass_kg, raw, body, False)
    for part, m in zip(node.parts, masses):
        part.mass_kg = float(m)
