"""What the agent knows before it sees anything, learnt from ALFRED's train plans.

`INTERACTION_HORIZON[type]`: the horizon (degrees down) at which ALFRED's expert most often
interacts with an object of that type (its mode over the 6,380 train plans: fridges and sinks
60, counters and drawers 45, floor lamps 0). The agent faces a target at this horizon first
and looks around it when the target is not in view. `interaction_horizons` recomputes the
table (tests check that it equals this one on the vendored train split).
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
