"""Catalogues for procedural houses: object sizes and the furniture modules of each room type.

A *module* is one piece of furniture (or a counter section, an appliance on its counter, a
holder on a wall) built in a wall-aligned local frame (`Slot`): u runs along the wall, v away
from it into the room, y up. `procgen` decides where slots go; the module functions here only
say what a piece looks like and which receptacles it offers. Sizes are metres, loosely after
AI2-THOR's assets, rounded so that objects stay a few pixels wide at 100-300 px.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import numpy as np

from escape_jax.sim.builder import add_openable

ROOM_TYPES = ("Kitchen", "LivingRoom", "Bedroom", "Bathroom")

# (x width, y height, z depth) of small objects, metres.
SIZES = {
    "AlarmClock": (0.14, 0.10, 0.08), "Apple": (0.09, 0.09, 0.09), "BaseballBat": (0.75, 0.07, 0.07),
    "BasketBall": (0.24, 0.24, 0.24), "Book": (0.18, 0.04, 0.25), "Bowl": (0.18, 0.07, 0.18),
    "Box": (0.34, 0.22, 0.28), "Bread": (0.26, 0.12, 0.13), "ButterKnife": (0.20, 0.02, 0.03),
    "CD": (0.13, 0.01, 0.13), "Candle": (0.07, 0.13, 0.07), "CellPhone": (0.07, 0.015, 0.14),
    "Cloth": (0.25, 0.02, 0.25), "CreditCard": (0.09, 0.008, 0.06), "Cup": (0.08, 0.10, 0.08),
    "DishSponge": (0.10, 0.04, 0.07), "Egg": (0.05, 0.06, 0.05), "Fork": (0.18, 0.02, 0.03),
    "Glassbottle": (0.08, 0.25, 0.08), "HandTowel": (0.22, 0.30, 0.03), "Kettle": (0.20, 0.22, 0.16),
    "KeyChain": (0.07, 0.015, 0.06), "Knife": (0.28, 0.02, 0.04), "Ladle": (0.30, 0.06, 0.08),
    "Laptop": (0.34, 0.03, 0.24), "Lettuce": (0.16, 0.14, 0.16), "Mug": (0.10, 0.10, 0.09),
    "Newspaper": (0.30, 0.02, 0.22), "Pan": (0.28, 0.06, 0.28), "PaperTowel": (0.12, 0.24, 0.12),
    "Pen": (0.14, 0.015, 0.015), "Pencil": (0.17, 0.012, 0.012), "PepperShaker": (0.05, 0.10, 0.05),
    "Pillow": (0.50, 0.14, 0.35), "Plate": (0.24, 0.025, 0.24), "Plunger": (0.18, 0.45, 0.18),
    "Pot": (0.24, 0.16, 0.24), "Potato": (0.10, 0.07, 0.07), "RemoteControl": (0.05, 0.025, 0.17),
    "SaltShaker": (0.05, 0.10, 0.05), "SoapBar": (0.09, 0.04, 0.06), "SoapBottle": (0.08, 0.20, 0.08),
    "Spatula": (0.30, 0.03, 0.08), "Spoon": (0.18, 0.02, 0.04), "SprayBottle": (0.10, 0.25, 0.08),
    "Statue": (0.12, 0.25, 0.12), "TennisRacket": (0.68, 0.04, 0.27), "TissueBox": (0.24, 0.10, 0.12),
    "ToiletPaper": (0.12, 0.11, 0.12), "ToiletPaperRoll": (0.12, 0.11, 0.12),
    "Tomato": (0.09, 0.08, 0.09), "Towel": (0.45, 0.55, 0.04), "Vase": (0.14, 0.28, 0.14),
    "Watch": (0.05, 0.02, 0.06), "WateringCan": (0.30, 0.25, 0.15), "WineBottle": (0.08, 0.32, 0.08),
}

# Small objects each room type draws from (ALFRED's typical contents of such rooms).
SMALL_POOL = {
    "Kitchen": ("Apple", "Bread", "Lettuce", "Potato", "Tomato", "Egg", "Knife", "ButterKnife",
                "Fork", "Spoon", "Spatula", "Ladle", "Bowl", "Plate", "Cup", "Mug", "Pan", "Pot",
                "Kettle", "SaltShaker", "PepperShaker", "DishSponge", "SoapBottle", "WineBottle",
                "Glassbottle", "Vase", "PaperTowel"),
    "LivingRoom": ("RemoteControl", "Book", "Newspaper", "KeyChain", "CreditCard", "CellPhone",
                   "Laptop", "Pillow", "Box", "Statue", "Vase", "Watch", "TissueBox", "Candle",
                   "WateringCan", "Bowl", "Plate"),
    "Bedroom": ("AlarmClock", "Book", "CD", "CellPhone", "CreditCard", "KeyChain", "Laptop",
                "Pillow", "Pen", "Pencil", "BaseballBat", "BasketBall", "TennisRacket", "Cloth",
                "Mug", "Bowl", "Box", "Watch", "TissueBox", "Statue", "Vase"),
    "Bathroom": ("SoapBar", "SoapBottle", "ToiletPaper", "HandTowel", "Towel", "Cloth",
                 "SprayBottle", "Candle", "DishSponge", "Plunger", "TissueBox", "PaperTowel"),
}


@dataclasses.dataclass
class Slot:
    """A wall-aligned local frame: u along wall `wall` from `u0`, v into the room from `v0`.

    Walls: 0 is z = 0 (fronts face +z), 1 is x = W (face -x), 2 is z = D (face -z), 3 is
    x = 0 (face +x). `front` is the box face (state.py's numbering) looking into the room.
    """

    wall: int
    u0: float
    width: float
    depth: float
    room: tuple[float, float]
    v0: float = 0.0

    @property
    def front(self) -> int:
        return (5, 0, 4, 1)[self.wall]

    def rect(self, a: float, b: float, v_a: float, v_b: float) -> tuple[float, float, float, float]:
        """World (x0, x1, z0, z1) of local u in [a, b], v in [v_a, v_b] (relative to the slot)."""
        w, d = self.room
        u_a, u_b = self.u0 + a, self.u0 + b
        v_a, v_b = self.v0 + v_a, self.v0 + v_b
        if self.wall == 0:
            return u_a, u_b, v_a, v_b
        if self.wall == 2:
            return w - u_b, w - u_a, d - v_b, d - v_a
        if self.wall == 1:
            return w - v_b, w - v_a, u_a, u_b
        return v_a, v_b, d - u_b, d - u_a

    def box(self, a, b, v_a, v_b, y0, y1) -> tuple[np.ndarray, np.ndarray]:
        x0, x1, z0, z1 = self.rect(a, b, v_a, v_b)
        return np.array([x0, y0, z0], np.float32), np.array([x1, y1, z1], np.float32)

    def footprint(self) -> tuple[float, float, float, float]:
        return self.rect(0.0, self.width, 0.0, self.depth)


@dataclasses.dataclass
class Recep:
    """A receptacle small objects may start in/on: its index, headroom, and (for openables) the
    face items should stay near so that they show through the open front."""

    idx: int
    clearance: float
    front: int | None = None


def _openable(sb, typ, slot, a, b, v_a, v_b, y0, y1, made, clearance=None):
    lo, hi = slot.box(a, b, v_a, v_b, y0, y1)
    idx = add_openable(sb, typ, lo, hi, slot.front)
    made.append(Recep(idx, clearance if clearance is not None else (y1 - y0) - 0.06, slot.front))
    return idx


def _surface(sb, typ, slot, a, b, v_a, v_b, y0, y1, made, clearance=0.45, free=None):
    """A block whose top is a placement surface; `free` = (a, b) limits it along u."""
    lo, hi = slot.box(a, b, v_a, v_b, y0, y1)
    surface = None
    if free is not None:
        slo, shi = slot.box(free[0], free[1], v_a, v_b, y1, y1)
        surface = (slo, shi)
    idx = sb.add_object(typ, lo, hi, surface=surface)
    sb.add_box(idx, lo, hi)
    made.append(Recep(idx, clearance))
    return idx


def _deco(sb, typ, slot, a, b, v_a, v_b, y0, y1, shade=1.0):
    lo, hi = slot.box(a, b, v_a, v_b, y0, y1)
    idx = sb.add_object(typ, lo, hi)
    sb.add_box(idx, lo, hi, shade=shade)
    return idx


# -- kitchen ---------------------------------------------------------------------------------

def fridge(sb, s, rng, made):
    idx = _openable(sb, "Fridge", s, 0.02, s.width - 0.02, 0.02, s.depth, 0.0, 1.8, made, 0.4)
    # one shelf inside at 0.8 m: items stand on it, level with a standing agent's view
    lo, hi = s.box(0.05, s.width - 0.05, 0.05, s.depth - 0.05, 0.78, 0.8)
    sb.add_box(idx, lo, hi, shade=0.9)
    o = sb.objs[idx]
    o.surf_lo, o.surf_hi = lo.copy(), hi.copy()
    o.surf_lo[1] = o.surf_hi[1] = 0.8
    made[-1].clearance = 0.4


def counter(sb, s, rng, made, appliance=None):
    """A counter section: cabinets or a drawer over a cabinet, under a counter top, maybe an
    appliance standing at one end of the top."""
    free = (0.0, s.width)
    if appliance is not None:
        aw = {"Microwave": 0.5, "CoffeeMachine": 0.28, "Toaster": 0.26}[appliance]
        free = (aw + 0.05, s.width)
        if appliance == "Microwave":
            _openable(sb, "Microwave", s, 0.02, aw, 0.1, 0.5, 0.9, 1.2, made, 0.2)
        elif appliance == "CoffeeMachine":
            _surface(sb, "CoffeeMachine", s, 0.02, aw, 0.1, 0.4, 0.9, 1.25, made, 0.15)
        else:
            _deco(sb, "Toaster", s, 0.02, aw, 0.2, 0.42, 0.9, 1.1)
    _surface(sb, "CounterTop", s, 0, s.width, 0, s.depth, 0.86, 0.9, made, 0.5, free=free)
    n = max(1, int(round(s.width / 0.55)))
    w = s.width / n
    for k in range(n):
        a, b = k * w + 0.01, (k + 1) * w - 0.01
        if rng.random() < 0.35:
            _openable(sb, "Drawer", s, a, b, 0.03, s.depth - 0.04, 0.62, 0.84, made)
            _openable(sb, "Cabinet", s, a, b, 0.03, s.depth - 0.04, 0.05, 0.6, made)
        else:
            _openable(sb, "Cabinet", s, a, b, 0.03, s.depth - 0.04, 0.05, 0.84, made)


def sink(sb, s, rng, made):
    _openable(sb, "Cabinet", s, 0.02, s.width - 0.02, 0.03, s.depth - 0.04, 0.05, 0.84, made)
    _deco(sb, "Sink", s, 0, s.width, 0, s.depth, 0.84, 0.9, shade=0.9)
    basin = _surface(sb, "SinkBasin", s, 0.12, s.width - 0.12, 0.12, s.depth - 0.06, 0.88, 0.905,
                     made, 0.4)
    faucet = _deco(sb, "Faucet", s, s.width / 2 - 0.04, s.width / 2 + 0.04, 0.02, 0.1, 0.9, 1.15)
    sb.link_basin(faucet, basin)


def stove(sb, s, rng, made):
    _deco(sb, "StoveKnob", s, 0, s.width, 0, s.depth, 0.0, 0.9, shade=0.7)
    cols = 2
    rows = 2 if rng.random() < 0.6 else 1
    for i in range(cols):
        for j in range(rows):
            a = 0.08 + i * (s.width - 0.16) / cols
            v = 0.08 + j * 0.26 if rows == 2 else 0.18
            _surface(sb, "StoveBurner", s, a + 0.02, a + 0.24, v, v + 0.22, 0.9, 0.92, made, 0.4)


def upper_cabinet(sb, s, rng, made):
    _openable(sb, "Cabinet", s, 0.02, s.width - 0.02, 0.0, s.depth, 1.5, 2.1, made)


def garbage(sb, s, rng, made):
    _surface(sb, "GarbageCan", s, 0.02, s.width - 0.02, 0.02, s.depth - 0.02, 0.0, 0.42, made, 0.4)


def dining_table(sb, s, rng, made):
    t = _surface(sb, "DiningTable", s, 0, s.width, 0, s.depth, 0.71, 0.75, made, 0.6)
    sb.add_box(t, *s.box(s.width / 2 - 0.1, s.width / 2 + 0.1, s.depth / 2 - 0.1,
                         s.depth / 2 + 0.1, 0.0, 0.71), shade=0.8)


# -- living room and bedroom -----------------------------------------------------------------

def _seat(sb, typ, s, seat_h, made):
    lo, hi = s.box(0, s.width, 0, s.depth, 0.0, 0.8)
    surf = s.box(0.12, s.width - 0.12, 0.25, s.depth - 0.05, seat_h, seat_h)
    idx = sb.add_object(typ, lo, hi, surface=surf)
    sb.add_box(idx, *s.box(0, s.width, 0, s.depth, 0.0, seat_h))
    sb.add_box(idx, *s.box(0, s.width, 0, 0.22, seat_h, 0.8), shade=0.85)
    made.append(Recep(idx, 0.4))


def sofa(sb, s, rng, made):
    _seat(sb, "Sofa", s, 0.45, made)


def armchair(sb, s, rng, made):
    _seat(sb, "ArmChair", s, 0.45, made)


def coffee_table(sb, s, rng, made):
    _surface(sb, "CoffeeTable", s, 0, s.width, 0, s.depth, 0.0, 0.45, made, 0.6)


def tv_stand(sb, s, rng, made):
    _surface(sb, "TVStand", s, 0, s.width, 0, s.depth, 0.0, 0.5, made, 0.3,
             free=(0.0, 0.3))
    _deco(sb, "Television", s, s.width / 2 - 0.42, s.width / 2 + 0.42, 0.1, 0.16, 0.5, 1.0)


def side_table(sb, s, rng, made, lamp=False):
    free = (0.0, s.width) if not lamp else (0.0, s.width - 0.2)
    _surface(sb, "SideTable", s, 0, s.width, 0, s.depth, 0.45, 0.6, made, 0.5, free=free)
    _openable(sb, "Drawer", s, 0.03, s.width - 0.03, 0.03, s.depth - 0.03, 0.28, 0.44, made)
    sb.add_box(made[-2].idx, *s.box(0.02, s.width - 0.02, 0.02, s.depth - 0.02, 0.0, 0.27),
               shade=0.8)
    if lamp:
        _desk_lamp(sb, s, s.width - 0.18, 0.6)


def _desk_lamp(sb, s, a, y):
    lo, hi = s.box(a, a + 0.16, 0.12, 0.28, y, y + 0.45)
    idx = sb.add_object("DeskLamp", lo, hi)
    sb.add_box(idx, *s.box(a + 0.06, a + 0.10, 0.18, 0.22, y, y + 0.3), shade=0.8)
    sb.add_box(idx, *s.box(a, a + 0.16, 0.12, 0.28, y + 0.3, y + 0.45))


def floor_lamp(sb, s, rng, made):
    lo, hi = s.box(0, s.width, 0, s.depth, 0.0, 1.6)
    idx = sb.add_object("FloorLamp", lo, hi)
    c = s.width / 2
    sb.add_box(idx, *s.box(c - 0.12, c + 0.12, 0.05, 0.29, 0.0, 0.04), shade=0.7)
    sb.add_box(idx, *s.box(c - 0.025, c + 0.025, 0.145, 0.195, 0.04, 1.3), shade=0.8)
    sb.add_box(idx, *s.box(0, s.width, 0, s.depth, 1.3, 1.6))


def shelves(sb, s, rng, made):
    """A shelving unit: side panels (decor) and three Shelf boards."""
    heights = (0.35, 0.75, 1.15)
    for k, y in enumerate(heights):
        top = heights[k + 1] if k + 1 < len(heights) else 1.6
        _surface(sb, "Shelf", s, 0.04, s.width - 0.04, 0.0, s.depth, y - 0.03, y, made,
                 min(0.35, top - y - 0.05))
    _deco(sb, "Shelf", s, 0.0, 0.04, 0.0, s.depth, 0.0, 1.2, shade=0.8)
    _deco(sb, "Shelf", s, s.width - 0.04, s.width, 0.0, s.depth, 0.0, 1.2, shade=0.8)


def bed(sb, s, rng, made):
    lo, hi = s.box(0, s.width, 0, s.depth, 0.0, 1.0)
    surf = s.box(0.15, s.width - 0.15, 0.45, s.depth - 0.25, 0.55, 0.55)
    idx = sb.add_object("Bed", lo, hi, surface=surf)
    sb.add_box(idx, *s.box(0, s.width, 0.08, s.depth, 0.0, 0.55))
    sb.add_box(idx, *s.box(0, s.width, 0.0, 0.08, 0.0, 1.0), shade=0.75)
    made.append(Recep(idx, 0.4))


def desk(sb, s, rng, made, lamp=None):
    lamp = rng.random() < 0.5 if lamp is None else lamp
    free = (0.0, s.width - 0.25) if lamp else None
    t = _surface(sb, "Desk", s, 0, s.width, 0, s.depth, 0.71, 0.75, made, 0.5, free=free)
    sb.add_box(t, *s.box(0.0, 0.05, 0.05, s.depth - 0.05, 0.0, 0.71), shade=0.8)
    sb.add_box(t, *s.box(s.width - 0.05, s.width, 0.05, s.depth - 0.05, 0.0, 0.71), shade=0.8)
    _openable(sb, "Drawer", s, 0.1, 0.55, 0.05, s.depth - 0.05, 0.55, 0.7, made)
    if lamp:
        _desk_lamp(sb, s, s.width - 0.22, 0.75)


def dresser(sb, s, rng, made):
    _surface(sb, "Dresser", s, 0, s.width, 0, s.depth, 0.85, 0.9, made, 0.5)
    n = 3
    for k in range(n):
        y0 = 0.05 + k * 0.27
        _openable(sb, "Drawer", s, 0.03, s.width - 0.03, 0.02, s.depth - 0.03, y0, y0 + 0.25, made)


def safe(sb, s, rng, made):
    _openable(sb, "Safe", s, 0.0, s.width, 0.0, s.depth, 0.0, 0.45, made)


def hamper(sb, s, rng, made):
    _surface(sb, "LaundryHamper", s, 0.0, s.width, 0.0, s.depth, 0.0, 0.6, made, 0.3)


# -- bathroom --------------------------------------------------------------------------------

def toilet(sb, s, rng, made):
    lo, hi = s.box(0, s.width, 0, s.depth, 0.0, 0.8)
    surf = s.box(0.05, s.width - 0.05, 0.02, 0.2, 0.8, 0.8)
    idx = sb.add_object("Toilet", lo, hi, surface=surf)
    sb.add_box(idx, *s.box(0, s.width, 0, 0.22, 0.0, 0.8), shade=0.9)
    sb.add_box(idx, *s.box(0.03, s.width - 0.03, 0.22, s.depth, 0.0, 0.42))
    made.append(Recep(idx, 0.3))


def vanity(sb, s, rng, made):
    _openable(sb, "Cabinet", s, 0.02, s.width / 2 - 0.01, 0.03, s.depth - 0.04, 0.05, 0.78, made)
    _openable(sb, "Drawer", s, s.width / 2 + 0.01, s.width - 0.02, 0.03, s.depth - 0.04, 0.55,
              0.78, made)
    _surface(sb, "CounterTop", s, 0, s.width, 0, s.depth, 0.8, 0.85, made, 0.45,
             free=(s.width - 0.2, s.width))
    basin = _surface(sb, "SinkBasin", s, 0.1, s.width - 0.3, 0.1, s.depth - 0.06, 0.83, 0.855,
                     made, 0.4)
    faucet = _deco(sb, "Faucet", s, (s.width - 0.2) / 2 - 0.04, (s.width - 0.2) / 2 + 0.04,
                   0.02, 0.09, 0.85, 1.05)
    sb.link_basin(faucet, basin)


def bathtub(sb, s, rng, made):
    lo, hi = s.box(0, s.width, 0, s.depth, 0.0, 0.55)
    idx = sb.add_object("Bathtub", lo, hi)
    r = 0.08
    for a, b, va, vb in ((0, s.width, 0, r), (0, s.width, s.depth - r, s.depth),
                         (0, r, r, s.depth - r), (s.width - r, s.width, r, s.depth - r)):
        sb.add_box(idx, *s.box(a, b, va, vb, 0.0, 0.55))
    _surface(sb, "BathtubBasin", s, r, s.width - r, r, s.depth - r, 0.0, 0.2, made, 0.3)


def _holder(sb, typ, s, y_bar, item_h, made):
    lo, hi = s.box(0, s.width, 0, 0.08, y_bar - 0.03, y_bar)
    y_item = y_bar - item_h + 0.02
    surf = s.box(0.05, s.width - 0.05, 0.08, 0.1, y_item, y_item)
    idx = sb.add_object(typ, lo, hi, surface=surf)
    sb.add_box(idx, lo, hi)
    made.append(Recep(idx, item_h + 0.01))


def towel_holder(sb, s, rng, made):
    _holder(sb, "TowelHolder", s, 1.15, 0.55, made)


def hand_towel_holder(sb, s, rng, made):
    _holder(sb, "HandTowelHolder", s, 1.25, 0.30, made)


def paper_hanger(sb, s, rng, made):
    _holder(sb, "ToiletPaperHanger", s, 0.75, 0.11, made)


@dataclasses.dataclass(frozen=True)
class Module:
    """A piece of furniture: its builder, width range, depth, and how it is placed.

    place: "wall" (back to a wall), "run" (contiguous kitchen counter run), "free" (in the room,
    away from walls), "mount" (on a wall above the floor; does not block walking).
    """

    name: str
    build: Callable
    width: tuple[float, float]
    depth: float
    place: str = "wall"
    provides: tuple[str, ...] = ()
    height: float = 1.0        # top of the module's volume
    kw: tuple = ()
    bottom: float = 0.0        # bottom of the volume (above the floor for wall mounts)


M = Module
MODULES = {m.name: m for m in (
    M("fridge", fridge, (0.8, 0.8), 0.75, "run", ("Fridge",), 1.8),
    M("counter", counter, (0.6, 1.2), 0.6, "run", ("CounterTop", "Cabinet", "Drawer"), 0.9),
    M("counter_microwave", counter, (0.9, 1.1), 0.6, "run", ("CounterTop", "Microwave", "Cabinet"),
      1.2, (("appliance", "Microwave"),)),
    M("counter_coffee", counter, (0.7, 0.9), 0.6, "run", ("CounterTop", "CoffeeMachine", "Cabinet"),
      1.25, (("appliance", "CoffeeMachine"),)),
    M("counter_toaster", counter, (0.7, 0.9), 0.6, "run", ("CounterTop", "Cabinet"),
      1.1, (("appliance", "Toaster"),)),
    M("sink", sink, (0.8, 1.0), 0.6, "run", ("SinkBasin", "Cabinet"), 1.15),
    M("stove", stove, (0.6, 0.75), 0.6, "run", ("StoveBurner",), 0.92),
    M("upper_cabinet", upper_cabinet, (0.5, 0.7), 0.35, "mount", ("Cabinet",), 2.1, (), 1.5),
    M("garbage", garbage, (0.35, 0.35), 0.35, "wall", ("GarbageCan",), 0.42),
    M("dining_table", dining_table, (1.0, 1.4), 0.8, "free", ("DiningTable",), 0.75),
    M("sofa", sofa, (1.6, 2.1), 0.9, "wall", ("Sofa",), 0.8),
    M("armchair", armchair, (0.85, 0.95), 0.85, "wall", ("ArmChair",), 0.8),
    M("coffee_table", coffee_table, (0.9, 1.2), 0.6, "free", ("CoffeeTable",), 0.45),
    M("tv_stand", tv_stand, (1.2, 1.6), 0.45, "wall", ("TVStand",), 1.0),
    M("side_table", side_table, (0.5, 0.6), 0.5, "wall", ("SideTable", "Drawer"), 0.6),
    M("side_table_lamp", side_table, (0.5, 0.6), 0.5, "wall", ("SideTable", "Drawer", "DeskLamp"),
      1.05, (("lamp", True),)),
    M("floor_lamp", floor_lamp, (0.35, 0.35), 0.35, "wall", ("FloorLamp",), 1.6),
    M("shelves", shelves, (0.7, 1.0), 0.35, "wall", ("Shelf",), 1.2),
    M("bed", bed, (1.3, 1.6), 2.0, "wall", ("Bed",), 1.0),
    M("desk", desk, (1.0, 1.3), 0.6, "wall", ("Desk", "Drawer"), 1.2),
    M("desk_lamp", desk, (1.0, 1.3), 0.6, "wall", ("Desk", "Drawer", "DeskLamp"), 1.2,
      (("lamp", True),)),
    M("dresser", dresser, (0.9, 1.2), 0.5, "wall", ("Dresser", "Drawer"), 0.9),
    M("safe", safe, (0.45, 0.45), 0.45, "wall", ("Safe",), 0.45),
    M("hamper", hamper, (0.45, 0.45), 0.45, "wall", ("LaundryHamper",), 0.6),
    M("toilet", toilet, (0.45, 0.45), 0.7, "wall", ("Toilet",), 0.8),
    M("vanity", vanity, (0.9, 1.2), 0.55, "wall", ("CounterTop", "SinkBasin", "Cabinet", "Drawer"),
      1.05),
    M("bathtub", bathtub, (1.5, 1.7), 0.75, "wall", ("BathtubBasin",), 0.55),
    M("towel_holder", towel_holder, (0.5, 0.6), 0.1, "mount", ("TowelHolder",), 1.15, (), 0.55),
    M("hand_towel_holder", hand_towel_holder, (0.3, 0.3), 0.1, "mount", ("HandTowelHolder",),
      1.25, (), 0.9),
    M("paper_hanger", paper_hanger, (0.2, 0.2), 0.1, "mount", ("ToiletPaperHanger",),
      0.75, (), 0.6),
)}


@dataclasses.dataclass(frozen=True)
class RoomSpec:
    """A room type: side lengths, modules with (min, max) counts, and the small-object count."""

    size: tuple[float, float]
    modules: tuple[tuple[str, int, int], ...]
    n_small: tuple[int, int]
    l_shape: float = 0.0       # probability of a walled-off corner (an L-shaped room)


ROOMS = {
    "Kitchen": RoomSpec((4.0, 5.5), (
        ("fridge", 1, 1), ("sink", 1, 1), ("stove", 1, 1), ("counter_microwave", 1, 1),
        ("counter_coffee", 1, 1), ("counter_toaster", 0, 1), ("counter", 1, 2),
        ("upper_cabinet", 0, 2), ("garbage", 1, 1), ("dining_table", 0, 1), ("shelves", 0, 1)),
        (10, 18), 0.3),
    "LivingRoom": RoomSpec((4.0, 6.0), (
        ("sofa", 1, 1), ("coffee_table", 1, 1), ("tv_stand", 1, 1), ("armchair", 0, 1),
        ("side_table_lamp", 0, 1), ("side_table", 0, 1), ("floor_lamp", 0, 1), ("shelves", 0, 1),
        ("dresser", 0, 1), ("garbage", 0, 1), ("dining_table", 0, 1)),
        (8, 14), 0.3),
    "Bedroom": RoomSpec((3.5, 5.0), (
        ("bed", 1, 1), ("desk", 0, 1), ("dresser", 1, 1), ("side_table_lamp", 0, 1),
        ("side_table", 0, 1), ("shelves", 0, 1), ("safe", 0, 1), ("hamper", 0, 1),
        ("garbage", 0, 1), ("floor_lamp", 0, 1), ("desk_lamp", 0, 1), ("armchair", 0, 1)),
        (8, 14), 0.2),
    "Bathroom": RoomSpec((2.75, 3.75), (
        ("toilet", 1, 1), ("vanity", 1, 1), ("bathtub", 0, 1), ("towel_holder", 1, 1),
        ("hand_towel_holder", 0, 1), ("paper_hanger", 1, 1), ("garbage", 1, 1),
        ("shelves", 0, 1)),
        (6, 10), 0.0),
}


def provided_types(room_type: str) -> frozenset:
    """Every furniture type some module of this room type can bring."""
    return frozenset(t for name, _, _ in ROOMS[room_type].modules for t in MODULES[name].provides)


def modules_providing(room_type: str, type_name: str) -> list[str]:
    return [name for name, _, _ in ROOMS[room_type].modules if type_name in MODULES[name].provides]


def always_present(room_type: str) -> frozenset:
    """Furniture types every room of this type has (from modules with a minimum count)."""
    return frozenset(t for name, mn, _ in ROOMS[room_type].modules if mn > 0
                     for t in MODULES[name].provides)
