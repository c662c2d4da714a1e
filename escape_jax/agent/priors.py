"""What the agent knows before it sees anything, learnt from ALFRED's train plans.

`INTERACTION_HORIZON[type]`: the horizon (degrees down) at which ALFRED's expert most often
interacts with an object of that type (its mode over the 6,380 train plans: fridges and sinks
60, counters and drawers 45, floor lamps 0). The agent faces a target at this horizon first
and looks around it when the target is not in view. `interaction_horizons` recomputes the
table (tests check that it equals this one on the vendored train split).

`WHERE_FOUND[type]`: where ALFRED's expert finds an object of that type before it first
picks it up (the location of the plan's GotoLocation before the PickupObject, over the same
6,380 plans), as (receptacle type, share) of the plans, shares >= `MIN_SHARE`, most likely
first; the object's own type (found on the floor or where no receptacle is named) is left
out. A knife is on a counter top in 54% of the plans and on a dining table in 29%; a book on
a bed in 48%. The policy may inspect those receptacles first (`PolicyConfig.inspect_limit`,
off: with the shipped checkpoint it did not help, docs/agent.md); FILM's semantic search
policy learns the same kind of prior from maps. `where_found` recomputes it.
"""

from __future__ import annotations

from collections import Counter, defaultdict

DEFAULT_HORIZON = 45
INTERACTION_HORIZON = {
    "AlarmClock": 60, "Apple": 45, "AppleSliced": 45, "ArmChair": 60, "BaseballBat": 60,
    "BasketBall": 60, "BathtubBasin": 60, "Bed": 45, "Book": 60, "Bowl": 60, "Box": 60,
    "Bread": 45, "BreadSliced": 45, "ButterKnife": 45, "CD": 60, "Cabinet": 60, "Candle": 60,
    "Cart": 60, "CellPhone": 60, "Cloth": 60, "CoffeeMachine": 45, "CoffeeTable": 60,
    "CounterTop": 45, "CreditCard": 60, "Cup": 60, "Desk": 60, "DeskLamp": 60,
    "DiningTable": 60, "DishSponge": 45, "Drawer": 45, "Dresser": 60, "Egg": 60, "Faucet": 60,
    "FloorLamp": 0, "Fork": 45, "Fridge": 60, "GarbageCan": 60, "Glassbottle": 60,
    "HandTowel": 15, "Kettle": 45, "KeyChain": 60, "Knife": 45, "Ladle": 45, "Laptop": 60,
    "Lettuce": 45, "LettuceSliced": 60, "Microwave": 45, "Mug": 60, "Newspaper": 60,
    "Ottoman": 45, "Pan": 45, "Pen": 60, "Pencil": 60, "PepperShaker": 45, "Pillow": 60,
    "Plate": 60, "Plunger": 60, "Pot": 45, "Potato": 45, "PotatoSliced": 45,
    "RemoteControl": 60, "Safe": 60, "SaltShaker": 45, "Shelf": 45, "SideTable": 45,
    "SinkBasin": 60, "SoapBar": 60, "SoapBottle": 60, "Sofa": 60, "Spatula": 45, "Spoon": 45,
    "SprayBottle": 60, "Statue": 60, "StoveBurner": 45, "TennisRacket": 60, "TissueBox": 60,
    "Toilet": 15, "ToiletPaper": 60, "ToiletPaperHanger": 60, "Tomato": 45, "TomatoSliced": 45,
    "Vase": 60, "Watch": 60, "WateringCan": 60, "WineBottle": 60,
}
MIN_SHARE = 0.05
WHERE_FOUND: dict[str, tuple[tuple[str, float], ...]] = {
    "AlarmClock": (("Desk", 0.33), ("Shelf", 0.24), ("Dresser", 0.19), ("SideTable", 0.19)),
    "Apple": (("CounterTop", 0.29), ("DiningTable", 0.23), ("Microwave", 0.1),
        ("SinkBasin", 0.09), ("Fridge", 0.07), ("GarbageCan", 0.07)),
    "Book": (("Bed", 0.48), ("Desk", 0.21), ("Dresser", 0.09), ("CoffeeTable", 0.06),
        ("ArmChair", 0.05), ("SideTable", 0.05)),
    "Bowl": (("CounterTop", 0.12), ("Cabinet", 0.1), ("DiningTable", 0.09), ("Desk", 0.07)),
    "Box": (("Sofa", 0.07), ("CoffeeTable", 0.05), ("DiningTable", 0.05)),
    "Bread": (("CounterTop", 0.5), ("DiningTable", 0.36)),
    "ButterKnife": (("CounterTop", 0.61), ("DiningTable", 0.26), ("SinkBasin", 0.08)),
    "CD": (("Dresser", 0.31), ("Desk", 0.24), ("DiningTable", 0.12), ("SideTable", 0.11),
        ("GarbageCan", 0.06), ("Drawer", 0.05)),
    "Candle": (("CounterTop", 0.34), ("Toilet", 0.25), ("CoffeeTable", 0.07),
        ("SideTable", 0.06)),
    "CellPhone": (("Bed", 0.22), ("Desk", 0.16), ("Dresser", 0.14), ("SideTable", 0.13),
        ("CoffeeTable", 0.09), ("Shelf", 0.09), ("ArmChair", 0.05), ("DiningTable", 0.05)),
    "Cloth": (("BathtubBasin", 0.35), ("CounterTop", 0.25), ("Cabinet", 0.13),
        ("SinkBasin", 0.1)),
    "CreditCard": (("SideTable", 0.2), ("CoffeeTable", 0.18), ("Sofa", 0.13), ("Shelf", 0.11),
        ("Dresser", 0.1), ("ArmChair", 0.09), ("DiningTable", 0.08), ("Desk", 0.05)),
    "Cup": (("CounterTop", 0.19), ("Cabinet", 0.13), ("DiningTable", 0.11), ("Fridge", 0.08),
        ("SinkBasin", 0.07)),
    "DishSponge": (("CounterTop", 0.31), ("BathtubBasin", 0.11), ("Cabinet", 0.11),
        ("SinkBasin", 0.1), ("DiningTable", 0.09), ("GarbageCan", 0.08), ("Toilet", 0.05)),
    "Egg": (("CounterTop", 0.32), ("SinkBasin", 0.2), ("DiningTable", 0.16), ("Fridge", 0.08),
        ("GarbageCan", 0.08), ("Microwave", 0.08)),
    "Fork": (("CounterTop", 0.54), ("DiningTable", 0.28), ("SinkBasin", 0.15)),
    "Glassbottle": (("CounterTop", 0.21), ("Fridge", 0.21), ("Cabinet", 0.16),
        ("DiningTable", 0.16), ("SinkBasin", 0.16), ("GarbageCan", 0.11)),
    "Kettle": (("StoveBurner", 0.56), ("CounterTop", 0.26), ("Cabinet", 0.11),
        ("DiningTable", 0.08)),
    "KeyChain": (("SideTable", 0.18), ("CoffeeTable", 0.16), ("Sofa", 0.15), ("ArmChair", 0.12),
        ("Dresser", 0.09), ("Shelf", 0.09), ("DiningTable", 0.08)),
    "Knife": (("CounterTop", 0.54), ("DiningTable", 0.29), ("SinkBasin", 0.07)),
    "Ladle": (("CounterTop", 0.63), ("DiningTable", 0.23), ("Cabinet", 0.13)),
    "Laptop": (("Bed", 0.32), ("Sofa", 0.22), ("CoffeeTable", 0.11), ("DiningTable", 0.08),
        ("Desk", 0.06), ("SideTable", 0.06)),
    "Lettuce": (("DiningTable", 0.43), ("CounterTop", 0.38), ("SinkBasin", 0.05)),
    "Mug": (("CounterTop", 0.2), ("CoffeeMachine", 0.15), ("Cabinet", 0.06),
        ("DiningTable", 0.06), ("Fridge", 0.05), ("SinkBasin", 0.05)),
    "Newspaper": (("CoffeeTable", 0.24), ("SideTable", 0.19), ("Sofa", 0.12),
        ("ArmChair", 0.11), ("Dresser", 0.09), ("DiningTable", 0.08), ("Shelf", 0.08)),
    "Pan": (("StoveBurner", 0.28), ("CounterTop", 0.14)),
    "Pen": (("Desk", 0.29), ("Dresser", 0.19), ("Shelf", 0.16), ("SideTable", 0.14),
        ("DiningTable", 0.11)),
    "Pencil": (("Desk", 0.28), ("SideTable", 0.23), ("Shelf", 0.17), ("Dresser", 0.12),
        ("CoffeeTable", 0.06), ("DiningTable", 0.05)),
    "PepperShaker": (("CounterTop", 0.44), ("Cabinet", 0.28), ("DiningTable", 0.25)),
    "Pillow": (("Bed", 0.58), ("Sofa", 0.32), ("ArmChair", 0.09)),
    "Plate": (("CounterTop", 0.15), ("Cabinet", 0.11), ("DiningTable", 0.11)),
    "Pot": (("StoveBurner", 0.32), ("CounterTop", 0.07)),
    "Potato": (("CounterTop", 0.36), ("DiningTable", 0.17), ("SinkBasin", 0.1),
        ("Fridge", 0.09), ("Microwave", 0.08), ("GarbageCan", 0.05)),
    "RemoteControl": (("CoffeeTable", 0.31), ("Sofa", 0.17), ("SideTable", 0.1),
        ("DiningTable", 0.09), ("ArmChair", 0.08), ("Dresser", 0.05)),
    "SaltShaker": (("CounterTop", 0.43), ("DiningTable", 0.29), ("Cabinet", 0.21),
        ("SideTable", 0.07)),
    "SoapBar": (("CounterTop", 0.28), ("Toilet", 0.17), ("BathtubBasin", 0.1),
        ("GarbageCan", 0.1), ("Cabinet", 0.07), ("SinkBasin", 0.05)),
    "SoapBottle": (("CounterTop", 0.44), ("Toilet", 0.2), ("Cabinet", 0.11),
        ("GarbageCan", 0.06)),
    "Spatula": (("CounterTop", 0.55), ("DiningTable", 0.41)),
    "Spoon": (("CounterTop", 0.41), ("DiningTable", 0.26), ("SinkBasin", 0.19),
        ("SideTable", 0.06)),
    "SprayBottle": (("CounterTop", 0.39), ("Toilet", 0.28), ("GarbageCan", 0.12),
        ("Cabinet", 0.08), ("SideTable", 0.06)),
    "Statue": (("CoffeeTable", 0.26), ("DiningTable", 0.21), ("SideTable", 0.21),
        ("Shelf", 0.14)),
    "TissueBox": (("CounterTop", 0.23), ("DiningTable", 0.22), ("CoffeeTable", 0.16),
        ("SideTable", 0.11), ("Drawer", 0.08), ("Desk", 0.05), ("Dresser", 0.05)),
    "ToiletPaper": (("Toilet", 0.29), ("ToiletPaperHanger", 0.24), ("CounterTop", 0.22),
        ("GarbageCan", 0.09)),
    "Tomato": (("CounterTop", 0.38), ("DiningTable", 0.24), ("Fridge", 0.11),
        ("SinkBasin", 0.09), ("GarbageCan", 0.05)),
    "Vase": (("CoffeeTable", 0.28), ("Shelf", 0.22), ("DiningTable", 0.19), ("SideTable", 0.07),
        ("Dresser", 0.06)),
    "Watch": (("CoffeeTable", 0.23), ("DiningTable", 0.23), ("SideTable", 0.2),
        ("Dresser", 0.07), ("Drawer", 0.05), ("Shelf", 0.05)),
    "WateringCan": (("CoffeeTable", 0.12), ("Shelf", 0.08)),
    "WineBottle": (("CounterTop", 0.44), ("GarbageCan", 0.25), ("DiningTable", 0.16),
        ("Cabinet", 0.12)),
}
INTERACTIONS = ("PickupObject", "PutObject", "OpenObject", "CloseObject", "ToggleObjectOn",
                "ToggleObjectOff", "SliceObject")


def interaction_horizon(type_name: str) -> int:
    return INTERACTION_HORIZON.get(type_name, DEFAULT_HORIZON)


def interaction_horizons(trajs) -> dict[str, int]:
    """The most frequent horizon of the expert's interactions with each type (ties: the
    horizon counted first), replaying each plan's look actions from its start horizon."""
    from escape_jax.language.templates import object_type

    seen: dict[str, Counter] = defaultdict(Counter)
    for t in trajs:
        h = int(t["scene"]["init_action"]["horizon"])
        for low in t["plan"]["low_actions"]:
            api = low["api_action"]
            a = api["action"]
            if a == "LookDown":
                h += 15
            elif a == "LookUp":
                h -= 15
            elif a in INTERACTIONS:
                oid = api.get("receptacleObjectId") if a == "PutObject" else api.get("objectId")
                seen[object_type(oid)][h] += 1
    return {k: c.most_common(1)[0][0] for k, c in sorted(seen.items())}


def where_found(trajs, min_share: float = MIN_SHARE) -> dict[str, tuple[tuple[str, float], ...]]:
    """Per picked type, the receptacle types of the GotoLocation before its first pickup in a
    plan, with their shares of that type's plans (rounded to 0.01), >= `min_share`, most likely
    first (ties: alphabetical), the type itself left out; types found nowhere else are absent."""
    from escape_jax import categories as cat

    by_lower = {c.lower(): c for c in cat.CLASSES}
    seen: dict[str, Counter] = defaultdict(Counter)
    for t in trajs:
        where, picked = None, set()
        for h in t["plan"]["high_pddl"]:
            a = h["discrete_action"]
            if a["action"] == "GotoLocation":
                where = a["args"][0]
            elif a["action"] == "PickupObject":
                what = a["args"][0]
                if what not in picked and where is not None:
                    seen[by_lower.get(what, what)][by_lower.get(where, where)] += 1
                picked.add(what)
    out = {}
    for obj, c in sorted(seen.items()):
        total = sum(c.values())
        rows = sorted(((r, round(n / total, 2)) for r, n in c.items() if r != obj),
                      key=lambda x: (-x[1], x[0]))
        kept = tuple((r, v) for r, v in rows if v >= min_share and r in cat.CLASS_ID)
        if kept:
            out[obj] = kept
    return out


def likely_places(type_name: str) -> tuple[tuple[str, float], ...]:
    """WHERE_FOUND of a type, a sliced type read as the whole one (none: unknown)."""
    return WHERE_FOUND.get(type_name) or WHERE_FOUND.get(type_name.removesuffix("Sliced"), ())
