"""Category names, shapes and attribute vocabularies of the simulated world (public; importable by anyone).

Only names and physical facts live here. Where objects are likely to be found (the placement priors) is the
world generator's private data (``agent/sim/data/placement_priors.json``); the navigation policy must use its own
commonsense knowledge, never that table.

Sizes are metres: ``(w, d, h)`` = width along the supporting wall / x, depth, height.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

ROOM_TYPES: tuple[str, ...] = (
    "Kitchen",
    "LivingRoom",
    "Bedroom",
    "Bathroom",
    "Office",
    "DiningRoom",
    "Hallway",
)

STRUCTURAL_CATEGORIES: tuple[str, ...] = ("Floor", "Wall", "Ceiling")

ROBOTHOR_TARGETS: tuple[str, ...] = (
    "AlarmClock",
    "Apple",
    "BaseballBat",
    "BasketBall",
    "Bowl",
    "GarbageCan",
    "HousePlant",
    "Laptop",
    "Mug",
    "SprayBottle",
    "Television",
    "Vase",
)

RECEPTACLES: tuple[str, ...] = (
    "Counter",
    "Fridge",
    "Stove",
    "DiningTable",
    "Sofa",
    "TVStand",
    "CoffeeTable",
    "Bed",
    "Dresser",
    "Desk",
    "SideTable",
    "Shelving",
    "Toilet",
    "Sink",
    "Bathtub",
)

# Pseudo-receptacles: objects standing on a room's floor or hanging on its wall.
FLOOR = "Floor"
WALL = "Wall"


@dataclass(frozen=True, slots=True)
class ObjectKind:
    """Physical facts of a small-object category."""

    size_m: tuple[float, float, float]
    """Nominal (w, d, h) in metres for size ``medium``."""
    colors: tuple[str, ...]
    """Plausible colour names (keys of :data:`PALETTE`)."""
    materials: tuple[str, ...]
    """Plausible materials (keys of :data:`MATERIAL_TEXTURE`)."""
    shape: str = "box"
    """Key of the part layout used by the world builder (``box``, ``plant``, ``tv``, ``laptop``, ...)."""
    uncommon: bool = False
    """PASTURE-style uncommon object with weak or no room priors."""


SMALL_OBJECTS: dict[str, ObjectKind] = {
    # RoboTHOR targets
    "AlarmClock": ObjectKind((0.14, 0.07, 0.11), ("black", "white", "red", "blue"), ("plastic", "metal")),
    "Apple": ObjectKind((0.08, 0.08, 0.08), ("red", "green", "yellow"), ("organic",)),
    "BaseballBat": ObjectKind((0.84, 0.07, 0.07), ("brown", "black", "silver"), ("wood", "metal")),
    "BasketBall": ObjectKind((0.24, 0.24, 0.24), ("orange", "brown"), ("rubber",)),
    "Bowl": ObjectKind((0.16, 0.16, 0.07), ("white", "blue", "green", "red"), ("ceramic", "glass", "wood")),
    "GarbageCan": ObjectKind((0.3, 0.3, 0.45), ("gray", "black", "white", "blue"), ("plastic", "metal")),
    "HousePlant": ObjectKind((0.35, 0.35, 0.7), ("green",), ("organic",), shape="plant"),
    "Laptop": ObjectKind(
        (0.34, 0.24, 0.22), ("silver", "black", "gray"), ("metal", "plastic"), shape="laptop"
    ),
    "Mug": ObjectKind(
        (0.1, 0.09, 0.1), ("red", "blue", "white", "black", "green", "yellow"), ("ceramic", "glass")
    ),
    "SprayBottle": ObjectKind((0.08, 0.06, 0.25), ("blue", "white", "green", "yellow"), ("plastic",)),
    "Television": ObjectKind((1.0, 0.08, 0.6), ("black", "gray", "silver"), ("plastic",), shape="tv"),
    "Vase": ObjectKind((0.14, 0.14, 0.3), ("blue", "white", "red", "green", "yellow"), ("ceramic", "glass")),
    # look-alikes and everyday clutter
    "Cup": ObjectKind((0.08, 0.08, 0.11), ("white", "red", "blue", "green"), ("glass", "plastic", "ceramic")),
    "Bottle": ObjectKind((0.08, 0.08, 0.28), ("green", "white", "blue", "brown"), ("glass", "plastic")),
    "Book": ObjectKind((0.22, 0.16, 0.04), ("red", "blue", "green", "black", "yellow", "white"), ("paper",)),
    "Painting": ObjectKind((0.7, 0.04, 0.5), ("yellow", "blue", "red", "green"), ("wood",), shape="frame"),
    "Picture": ObjectKind((0.3, 0.03, 0.22), ("black", "white", "brown"), ("wood", "metal"), shape="frame"),
    "Clock": ObjectKind((0.3, 0.05, 0.3), ("white", "black", "brown"), ("wood", "plastic")),
    "Plate": ObjectKind((0.24, 0.24, 0.02), ("white", "blue"), ("ceramic",)),
    "Pot": ObjectKind((0.26, 0.26, 0.16), ("silver", "black", "red"), ("metal",)),
    "Pan": ObjectKind((0.3, 0.3, 0.06), ("black", "silver"), ("metal",)),
    "Kettle": ObjectKind((0.2, 0.16, 0.24), ("silver", "white", "black", "red"), ("metal", "plastic")),
    "Toaster": ObjectKind((0.28, 0.18, 0.2), ("silver", "white", "red", "black"), ("metal",)),
    "CellPhone": ObjectKind((0.08, 0.15, 0.01), ("black", "white", "silver"), ("plastic", "metal")),
    "RemoteControl": ObjectKind((0.05, 0.18, 0.02), ("black", "gray"), ("plastic",)),
    "Pillow": ObjectKind((0.5, 0.35, 0.14), ("white", "blue", "red", "yellow", "gray"), ("fabric",)),
    "TeddyBear": ObjectKind((0.25, 0.2, 0.32), ("brown", "white", "yellow"), ("fabric",)),
    "Candle": ObjectKind((0.07, 0.07, 0.14), ("white", "red", "yellow"), ("wax",)),
    "Statue": ObjectKind((0.14, 0.14, 0.35), ("white", "gray", "brown"), ("stone", "metal")),
    "Box": ObjectKind((0.3, 0.25, 0.22), ("brown", "white"), ("cardboard",)),
    "SoapBottle": ObjectKind((0.07, 0.05, 0.18), ("white", "blue", "green", "yellow"), ("plastic",)),
    "Towel": ObjectKind((0.4, 0.05, 0.5), ("white", "blue", "red", "yellow"), ("fabric",), shape="frame"),
    "TissueBox": ObjectKind((0.24, 0.12, 0.1), ("white", "blue"), ("cardboard",)),
    "DeskLamp": ObjectKind((0.18, 0.18, 0.45), ("black", "white", "silver"), ("metal",), shape="lamp"),
    "Tomato": ObjectKind((0.07, 0.07, 0.06), ("red",), ("organic",)),
    "Bread": ObjectKind((0.25, 0.12, 0.1), ("brown", "yellow"), ("organic",)),
    "WateringCan": ObjectKind((0.3, 0.15, 0.25), ("green", "yellow", "silver"), ("metal", "plastic")),
    "Newspaper": ObjectKind((0.3, 0.22, 0.02), ("white", "gray"), ("paper",)),
    # PASTURE-style uncommon objects
    "EspressoMachine": ObjectKind((0.3, 0.35, 0.38), ("silver", "black", "red"), ("metal",), uncommon=True),
    "GingerbreadHouse": ObjectKind((0.25, 0.2, 0.22), ("brown",), ("organic",), shape="house", uncommon=True),
    "WoodenToyPlane": ObjectKind((0.3, 0.28, 0.1), ("brown", "yellow"), ("wood",), uncommon=True),
    "ElectricGuitar": ObjectKind((0.4, 0.08, 1.0), ("white", "red", "black"), ("wood",), uncommon=True),
    "ToyTrain": ObjectKind((0.35, 0.08, 0.1), ("green", "red", "blue"), ("wood", "plastic"), uncommon=True),
    "GraphicsCard": ObjectKind((0.28, 0.12, 0.04), ("black", "green"), ("metal",), uncommon=True),
    "WickerBasket": ObjectKind((0.35, 0.3, 0.25), ("brown", "yellow"), ("wicker",), uncommon=True),
    "Surfboard": ObjectKind((0.5, 0.08, 1.7), ("blue", "white", "orange"), ("plastic",), uncommon=True),
    "RiceCooker": ObjectKind((0.28, 0.28, 0.25), ("white", "silver"), ("metal", "plastic"), uncommon=True),
    "CassettePlayer": ObjectKind(
        (0.2, 0.1, 0.06), ("black", "silver", "yellow"), ("plastic",), uncommon=True
    ),
    "LavaLamp": ObjectKind((0.12, 0.12, 0.4), ("red", "blue", "green"), ("glass",), uncommon=True),
    "Trophy": ObjectKind((0.12, 0.12, 0.3), ("yellow", "silver"), ("metal",), uncommon=True),
}

UNCOMMON_OBJECTS: tuple[str, ...] = tuple(c for c, k in SMALL_OBJECTS.items() if k.uncommon)
SMALL_OBJECT_CATEGORIES: tuple[str, ...] = tuple(SMALL_OBJECTS)

# Look-alikes a detector is likely to confuse with a target (for perception models' error profiles).
LOOKALIKES: dict[str, tuple[str, ...]] = {
    "Mug": ("Cup", "Bowl", "Vase"),
    "AlarmClock": ("Clock", "CellPhone", "TissueBox"),
    "Vase": ("Bottle", "Mug", "Candle"),
    "Television": ("Painting", "Picture", "Laptop"),
    "Laptop": ("Book", "Television", "Newspaper"),
    "SprayBottle": ("Bottle", "SoapBottle"),
    "Apple": ("Tomato", "BasketBall"),
    "BasketBall": ("Apple", "Pillow"),
    "Bowl": ("Plate", "Pot", "Mug"),
    "HousePlant": ("Vase", "Statue"),
    "GarbageCan": ("Box", "Pot"),
    "BaseballBat": ("Bread", "RemoteControl"),
}

PALETTE: dict[str, tuple[int, int, int]] = {
    "red": (200, 40, 40),
    "green": (50, 160, 60),
    "blue": (45, 80, 200),
    "yellow": (230, 200, 40),
    "orange": (235, 120, 30),
    "brown": (120, 75, 40),
    "black": (30, 30, 32),
    "white": (235, 235, 230),
    "gray": (130, 130, 135),
    "silver": (190, 192, 200),
}

# material -> (texture kind, noise amplitude); kinds: 0 flat, 1 fine noise, 2 stripes (grain), 3 coarse blotches
MATERIAL_TEXTURE: dict[str, tuple[int, float]] = {
    "plastic": (1, 0.04),
    "metal": (1, 0.02),
    "ceramic": (1, 0.03),
    "glass": (0, 0.0),
    "wood": (2, 0.12),
    "organic": (3, 0.10),
    "rubber": (3, 0.08),
    "paper": (1, 0.05),
    "fabric": (3, 0.10),
    "wax": (1, 0.03),
    "stone": (3, 0.12),
    "cardboard": (3, 0.08),
    "wicker": (2, 0.2),
}

SIZE_SCALE: dict[str, float] = {"small": 0.8, "medium": 1.0, "large": 1.25}

FURNITURE_COLORS: tuple[str, ...] = ("brown", "white", "gray", "black")
FURNITURE_MATERIALS: tuple[str, ...] = ("wood", "metal", "fabric", "stone")


_WORD_OVERRIDES = {"BasketBall": "basketball", "TVStand": "TV stand"}


def words(category: str) -> str:
    """Lower-case words of a CamelCase category: ``"AlarmClock"`` -> ``"alarm clock"``, ``"TVStand"`` -> ``"TV stand"``."""
    if category in _WORD_OVERRIDES:
        return _WORD_OVERRIDES[category]
    parts = re.findall(r"[A-Z]{2,}(?=[A-Z][a-z]|$)|[A-Z][a-z]*|[a-z]+", category)
    return " ".join(p if (len(p) > 1 and p.isupper()) else p.lower() for p in parts)
