"""A light BIT-6NAZA mesh built with trimesh: body box plus six wheel nodes, saved as GLB.

Scene graph: ``base_link`` → ``body``, and for each wheel ``<name>_steer`` (a node at the
wheel's contact point, rotated about z to steer) → ``<name>`` (the cylinder, rotated about its
axle to spin). A viewer steers and spins a wheel by setting those two nodes' transforms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studio.robot.bit6naza import DEFAULT_DESCRIPTION, WHEEL_NAMES, Bit6NazaParams


def build_scene(p: Bit6NazaParams):  # type: ignore[no-untyped-def]
    """The trimesh ``Scene`` of the robot (metres, z up, x forward)."""
    import trimesh

    scene = trimesh.Scene(base_frame="base_link")
    body = trimesh.creation.box(extents=(p.body_length_m, p.body_width_m, p.body_height_m))
    body.visual.face_colors = [200, 120, 40, 255]
    z_body = p.wheel_radius_m + p.ground_clearance_m * 0.5 + p.body_height_m * 0.5 - 0.04
    scene.add_geometry(
        body,
        node_name="body",
        geom_name="body",
        parent_node_name="base_link",
        transform=trimesh.transformations.translation_matrix([0, 0, z_body]),
    )
    for name, (x, y) in zip(WHEEL_NAMES, p.wheel_positions(), strict=True):
        steer = trimesh.transformations.translation_matrix([x, y, p.wheel_radius_m])
        scene.graph.update(frame_to=f"{name}_steer", frame_from="base_link", matrix=steer)
        wheel = trimesh.creation.cylinder(
            radius=p.wheel_radius_m, height=p.wheel_width_m, sections=24
        )
        wheel.visual.face_colors = [40, 40, 40, 255]
        # cylinder axis z → axle along body y
        axle = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
        scene.add_geometry(
            wheel,
            node_name=name,
            geom_name=name,
            parent_node_name=f"{name}_steer",
            transform=axle,
        )
    return scene


def write_glb(p: Bit6NazaParams, path: str | Path | None = None) -> Path:
    """Save the mesh as GLB (default: ``robots/bit6naza/bit6naza.glb``)."""
    out = Path(path) if path is not None else DEFAULT_DESCRIPTION.with_suffix(".glb")
    out.write_bytes(build_scene(p).export(file_type="glb"))
    return out


if __name__ == "__main__":
    from studio.robot.bit6naza import load_bit6naza

    print(write_glb(load_bit6naza()))
