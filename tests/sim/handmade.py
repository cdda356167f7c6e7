"""Small hand-built scenes with known geometry, for exact tests of rendering, collisions and success."""

from __future__ import annotations

from agent.sim.describe import finalize
from agent.sim.floorplan import structural_instances
from agent.sim.objects import object_parts
from agent.sim.world import Instance, Room, Scene

GREY = (200, 200, 200)


def two_rooms_with_vases() -> Scene:
    """Room 0 (LivingRoom) [0, 6] x [0, 4] and room 1 (Bedroom) [6, 10] x [0, 4], NO door between them.

    Vase 100 stands on room 0's floor with footprint x [3.00, 3.14], y [1.93, 2.07], 0.3 m tall.
    Vase 101 stands in room 1 just behind the shared wall: x [6.30, 6.44], y [1.93, 2.07].
    """
    rooms = [Room(0, "LivingRoom", 0.0, 0.0, 6.0, 4.0), Room(1, "Bedroom", 6.0, 0.0, 10.0, 4.0)]
    inst = structural_instances(rooms, [], 2.5, 0, [GREY, GREY], [(150, 110, 70), (150, 110, 70)])
    attrs = {"color": "red", "size": "medium", "material": "ceramic"}
    for iid, room_id, x0 in ((100, 0, 3.0), (101, 1, 6.3)):
        rect = (x0, 1.93, x0 + 0.14, 2.07)
        inst.append(
            Instance(
                iid,
                "Vase",
                "object",
                room_id,
                object_parts("Vase", rect, 0.0, 0.3, (200, 40, 40), "ceramic"),
                dict(attrs),
                support="on",
            )
        )
    scene = Scene(0, "default", 10.0, 4.0, rooms, [], inst)
    finalize(scene)
    return scene
