"""Object types, the 87 map/image classes, and ALFRED's interaction tables.

Everything the simulator and the model need to agree on lives here as plain Python tuples and
frozensets, plus `jnp`-ready lookup arrays built from them (see `type_tables`). Sources: ALFRED's
`gen/constants.py` (object list, receptacle compatibility, affordances), DISCO's 85 interest
objects, and the project's convention that the 87 classes are those 85 plus Floor and Other.
"""

from __future__ import annotations

import functools

import numpy as np

ALFRED_OBJECTS = (
    'AlarmClock',
    'Apple',
    'ArmChair',
    'BaseballBat',
    'BasketBall',
    'Bathtub',
    'BathtubBasin',
    'Bed',
    'Blinds',
    'Book',
    'Boots',
    'Bowl',
    'Box',
    'Bread',
    'ButterKnife',
    'Cabinet',
    'Candle',
    'Cart',
    'CD',
    'CellPhone',
    'Chair',
    'Cloth',
    'CoffeeMachine',
    'CounterTop',
    'CreditCard',
    'Cup',
    'Curtains',
    'Desk',
    'DeskLamp',
    'DishSponge',
    'Drawer',
    'Dresser',
    'Egg',
    'FloorLamp',
    'Footstool',
    'Fork',
    'Fridge',
    'GarbageCan',
    'Glassbottle',
    'HandTowel',
    'HandTowelHolder',
    'HousePlant',
    'Kettle',
    'KeyChain',
    'Knife',
    'Ladle',
    'Laptop',
    'LaundryHamper',
    'LaundryHamperLid',
    'Lettuce',
    'LightSwitch',
    'Microwave',
    'Mirror',
    'Mug',
    'Newspaper',
    'Ottoman',
    'Painting',
    'Pan',
    'PaperTowel',
    'PaperTowelRoll',
    'Pen',
    'Pencil',
    'PepperShaker',
    'Pillow',
    'Plate',
    'Plunger',
    'Poster',
    'Pot',
    'Potato',
    'RemoteControl',
    'Safe',
    'SaltShaker',
    'ScrubBrush',
    'Shelf',
    'ShowerDoor',
    'ShowerGlass',
    'Sink',
    'SinkBasin',
    'SoapBar',
    'SoapBottle',
    'Sofa',
    'Spatula',
    'Spoon',
    'SprayBottle',
    'Statue',
    'StoveBurner',
    'StoveKnob',
    'DiningTable',
    'CoffeeTable',
    'SideTable',
    'TeddyBear',
    'Television',
    'TennisRacket',
    'TissueBox',
    'Toaster',
    'Toilet',
    'ToiletPaper',
    'ToiletPaperHanger',
    'ToiletPaperRoll',
    'Tomato',
    'Towel',
    'TowelHolder',
    'TVStand',
    'Vase',
    'Watch',
    'WateringCan',
    'Window',
    'WineBottle',
)

RECEPTACLE_OBJECTS = {
    'ArmChair': frozenset(('BasketBall', 'Book', 'Box', 'CellPhone', 'Cloth', 'CreditCard', 'KeyChain', 'Laptop', 'Newspaper', 'Pillow', 'RemoteControl')),
    'BathtubBasin': frozenset(('Cloth', 'DishSponge', 'HandTowel', 'SoapBar')),
    'Bed': frozenset(('BaseballBat', 'BasketBall', 'Book', 'CellPhone', 'Laptop', 'Newspaper', 'Pillow', 'TennisRacket')),
    'Bowl': frozenset(('Apple', 'AppleSliced', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'DishSponge', 'Egg', 'Fork', 'KeyChain', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Mug', 'PaperTowel', 'Pen', 'Pencil', 'Potato', 'PotatoSliced', 'RemoteControl', 'Spatula', 'Spoon', 'Tomato', 'TomatoSliced', 'Watch')),
    'Box': frozenset(('AlarmClock', 'Book', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'DishSponge', 'Glassbottle', 'KeyChain', 'Mug', 'PaperTowel', 'Pen', 'Pencil', 'RemoteControl', 'Statue', 'TissueBox', 'Vase', 'Watch')),
    'Cabinet': frozenset(('Book', 'Bowl', 'Box', 'CD', 'Candle', 'Cloth', 'Cup', 'DishSponge', 'Glassbottle', 'HandTowel', 'Kettle', 'Ladle', 'Mug', 'Newspaper', 'Pan', 'PepperShaker', 'Plate', 'Plunger', 'Pot', 'SaltShaker', 'SoapBar', 'SoapBottle', 'SprayBottle', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Vase', 'WateringCan', 'WineBottle')),
    'Cart': frozenset(('Candle', 'Cloth', 'DishSponge', 'HandTowel', 'Mug', 'PaperTowel', 'Plunger', 'SoapBar', 'SoapBottle', 'SprayBottle', 'Statue', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Vase')),
    'CoffeeMachine': frozenset(('Mug',)),
    'CoffeeTable': frozenset(('AlarmClock', 'Apple', 'AppleSliced', 'BaseballBat', 'BasketBall', 'Book', 'Bowl', 'Box', 'Bread', 'BreadSliced', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'HandTowel', 'Kettle', 'KeyChain', 'Knife', 'Ladle', 'Laptop', 'Lettuce', 'LettuceSliced', 'Mug', 'Newspaper', 'Pan', 'PaperTowel', 'Pen', 'Pencil', 'PepperShaker', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'Spatula', 'Spoon', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Tomato', 'TomatoSliced', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'CounterTop': frozenset(('AlarmClock', 'Apple', 'AppleSliced', 'BaseballBat', 'BasketBall', 'Book', 'Bowl', 'Box', 'Bread', 'BreadSliced', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'HandTowel', 'Kettle', 'KeyChain', 'Knife', 'Ladle', 'Laptop', 'Lettuce', 'LettuceSliced', 'Mug', 'Newspaper', 'Pan', 'PaperTowel', 'Pen', 'Pencil', 'PepperShaker', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'Spatula', 'Spoon', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Tomato', 'TomatoSliced', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'Cup': frozenset(('ButterKnife', 'Fork', 'Spoon')),
    'Desk': frozenset(('AlarmClock', 'BasketBall', 'Book', 'Bowl', 'Box', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'Glassbottle', 'KeyChain', 'Laptop', 'Mug', 'Newspaper', 'Pen', 'Pencil', 'Plate', 'RemoteControl', 'SoapBottle', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'DiningTable': frozenset(('AlarmClock', 'Apple', 'AppleSliced', 'BaseballBat', 'BasketBall', 'Book', 'Bowl', 'Box', 'Bread', 'BreadSliced', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'HandTowel', 'Kettle', 'KeyChain', 'Knife', 'Ladle', 'Laptop', 'Lettuce', 'LettuceSliced', 'Mug', 'Newspaper', 'Pan', 'PaperTowel', 'Pen', 'Pencil', 'PepperShaker', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'Spatula', 'Spoon', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Tomato', 'TomatoSliced', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'Drawer': frozenset(('Book', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'DishSponge', 'Fork', 'HandTowel', 'KeyChain', 'Knife', 'Ladle', 'Newspaper', 'Pen', 'Pencil', 'PepperShaker', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'Spatula', 'Spoon', 'SprayBottle', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Watch', 'WateringCan')),
    'Dresser': frozenset(('AlarmClock', 'BasketBall', 'Book', 'Bowl', 'Box', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'Glassbottle', 'KeyChain', 'Laptop', 'Mug', 'Newspaper', 'Pen', 'Pencil', 'Plate', 'RemoteControl', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'Fridge': frozenset(('Apple', 'AppleSliced', 'Bowl', 'Bread', 'BreadSliced', 'Cup', 'Egg', 'Glassbottle', 'Lettuce', 'LettuceSliced', 'Mug', 'Pan', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'Tomato', 'TomatoSliced', 'WineBottle')),
    'GarbageCan': frozenset(('Apple', 'AppleSliced', 'Bread', 'BreadSliced', 'CD', 'Cloth', 'DishSponge', 'Egg', 'HandTowel', 'Lettuce', 'LettuceSliced', 'Newspaper', 'PaperTowel', 'Pen', 'Pencil', 'Potato', 'PotatoSliced', 'SoapBar', 'SoapBottle', 'SprayBottle', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Tomato', 'TomatoSliced', 'WineBottle')),
    'HandTowelHolder': frozenset(('HandTowel',)),
    'LaundryHamper': frozenset(('Cloth',)),
    'Microwave': frozenset(('Apple', 'AppleSliced', 'Bowl', 'Bread', 'BreadSliced', 'Cup', 'Egg', 'Glassbottle', 'Mug', 'Plate', 'Potato', 'PotatoSliced', 'Tomato', 'TomatoSliced')),
    'Mug': frozenset(('ButterKnife', 'Fork', 'KeyChain', 'Knife', 'Pen', 'Pencil', 'Spoon', 'Watch')),
    'Ottoman': frozenset(('BasketBall', 'Book', 'Box', 'CellPhone', 'Cloth', 'CreditCard', 'KeyChain', 'Laptop', 'Newspaper', 'Pillow', 'RemoteControl')),
    'Pan': frozenset(('Apple', 'AppleSliced', 'ButterKnife', 'DishSponge', 'Egg', 'Fork', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Potato', 'PotatoSliced', 'Spatula', 'Spoon', 'Tomato', 'TomatoSliced')),
    'Plate': frozenset(('AlarmClock', 'Apple', 'AppleSliced', 'Book', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'KeyChain', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Mug', 'PaperTowel', 'Pen', 'Pencil', 'Potato', 'PotatoSliced', 'Spatula', 'Spoon', 'TissueBox', 'Tomato', 'TomatoSliced', 'Watch')),
    'Pot': frozenset(('Apple', 'AppleSliced', 'ButterKnife', 'DishSponge', 'Egg', 'Fork', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Potato', 'PotatoSliced', 'Spatula', 'Spoon', 'Tomato', 'TomatoSliced')),
    'Safe': frozenset(('CD', 'CellPhone', 'CreditCard', 'KeyChain', 'Statue', 'Vase', 'Watch')),
    'Shelf': frozenset(('AlarmClock', 'Book', 'Bowl', 'Box', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'DishSponge', 'Glassbottle', 'HandTowel', 'Kettle', 'KeyChain', 'Mug', 'Newspaper', 'PaperTowel', 'Pen', 'Pencil', 'PepperShaker', 'Plate', 'Pot', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'SprayBottle', 'Statue', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'SideTable': frozenset(('AlarmClock', 'Apple', 'AppleSliced', 'BaseballBat', 'BasketBall', 'Book', 'Bowl', 'Box', 'Bread', 'BreadSliced', 'ButterKnife', 'CD', 'Candle', 'CellPhone', 'Cloth', 'CreditCard', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'HandTowel', 'Kettle', 'KeyChain', 'Knife', 'Ladle', 'Laptop', 'Lettuce', 'LettuceSliced', 'Mug', 'Newspaper', 'Pan', 'PaperTowel', 'Pen', 'Pencil', 'PepperShaker', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'RemoteControl', 'SaltShaker', 'SoapBar', 'SoapBottle', 'Spatula', 'Spoon', 'SprayBottle', 'Statue', 'TennisRacket', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll', 'Tomato', 'TomatoSliced', 'Vase', 'Watch', 'WateringCan', 'WineBottle')),
    'SinkBasin': frozenset(('Apple', 'AppleSliced', 'Bowl', 'ButterKnife', 'Cloth', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Glassbottle', 'HandTowel', 'Kettle', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Mug', 'Pan', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'SoapBar', 'Spatula', 'Spoon', 'Tomato', 'TomatoSliced')),
    'Sofa': frozenset(('BasketBall', 'Book', 'Box', 'CellPhone', 'Cloth', 'CreditCard', 'KeyChain', 'Laptop', 'Newspaper', 'Pillow', 'RemoteControl')),
    'StoveBurner': frozenset(('Kettle', 'Pan', 'Pot')),
    'TVStand': frozenset(('TissueBox',)),
    'Toaster': frozenset(('BreadSliced',)),
    'Toilet': frozenset(('Candle', 'Cloth', 'DishSponge', 'HandTowel', 'Newspaper', 'PaperTowel', 'SoapBar', 'SoapBottle', 'SprayBottle', 'TissueBox', 'ToiletPaper', 'ToiletPaperRoll')),
    'ToiletPaperHanger': frozenset(('ToiletPaper', 'ToiletPaperRoll')),
    'TowelHolder': frozenset(('Towel',)),
}

HEATABLE = frozenset(('Apple', 'AppleSliced', 'Bread', 'BreadSliced', 'Cup', 'Egg', 'Mug', 'Plate', 'Potato', 'PotatoSliced', 'Tomato', 'TomatoSliced'))
COOLABLE = frozenset(('Apple', 'AppleSliced', 'Bowl', 'Bread', 'BreadSliced', 'Cup', 'Egg', 'Lettuce', 'LettuceSliced', 'Mug', 'Pan', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'Tomato', 'TomatoSliced', 'WineBottle'))
CLEANABLE = frozenset(('Apple', 'AppleSliced', 'Bowl', 'ButterKnife', 'Cloth', 'Cup', 'DishSponge', 'Egg', 'Fork', 'Kettle', 'Knife', 'Ladle', 'Lettuce', 'LettuceSliced', 'Mug', 'Pan', 'Plate', 'Pot', 'Potato', 'PotatoSliced', 'SoapBar', 'Spatula', 'Spoon', 'Tomato', 'TomatoSliced'))
TOGGLEABLE = frozenset(('DeskLamp', 'FloorLamp'))
SLICEABLE = frozenset(('Apple', 'Bread', 'Egg', 'Lettuce', 'Potato', 'Tomato'))

SLICED_TYPES = ("AppleSliced", "BreadSliced", "LettuceSliced", "PotatoSliced", "TomatoSliced")
SLICE_OF = {"Apple": "AppleSliced", "Bread": "BreadSliced", "Lettuce": "LettuceSliced",
            "Potato": "PotatoSliced", "Tomato": "TomatoSliced"}
# Types that appear in ALFRED's scenes but not in OBJECTS, and the room shell.
EXTRA_SCENE_TYPES = ("Faucet", "Lamp", "ShowerCurtain", "ShowerHead")
SHELL_TYPES = ("Floor", "Wall", "Ceiling")

# Every type the simulator can hold; an object's `type` is an index into this tuple.
SIM_TYPES = ALFRED_OBJECTS + SLICED_TYPES + EXTRA_SCENE_TYPES + SHELL_TYPES
TYPE_ID = {name: i for i, name in enumerate(SIM_TYPES)}
NUM_SIM_TYPES = len(SIM_TYPES)

# DISCO's 85 interest objects (sorted as DISCO sorts them), then Floor and Other: the 87 classes
# of the semantic map and of the image segmentation.
INTEREST_OBJECTS = (
    "AlarmClock", "Apple", "AppleSliced", "ArmChair", "BaseballBat", "BasketBall", "BathtubBasin",
    "Bed", "Book", "Bowl", "Box", "Bread", "BreadSliced", "ButterKnife", "CD", "Cabinet", "Candle",
    "Cart", "CellPhone", "Cloth", "CoffeeMachine", "CoffeeTable", "CounterTop", "CreditCard",
    "Cup", "Desk", "DeskLamp", "DiningTable", "DishSponge", "Drawer", "Dresser", "Egg", "Faucet",
    "FloorLamp", "Fork", "Fridge", "GarbageCan", "Glassbottle", "HandTowel", "Kettle", "KeyChain",
    "Knife", "Ladle", "Laptop", "Lettuce", "LettuceSliced", "Microwave", "Mug", "Newspaper",
    "Ottoman", "Pan", "Pen", "Pencil", "PepperShaker", "Pillow", "Plate", "Plunger", "Pot",
    "Potato", "PotatoSliced", "RemoteControl", "Safe", "SaltShaker", "Shelf", "SideTable",
    "SinkBasin", "SoapBar", "SoapBottle", "Sofa", "Spatula", "Spoon", "SprayBottle", "Statue",
    "StoveBurner", "TennisRacket", "TissueBox", "Toilet", "ToiletPaper", "ToiletPaperHanger",
    "Tomato", "TomatoSliced", "Vase", "Watch", "WateringCan", "WineBottle",
)
CLASSES = INTEREST_OBJECTS + ("Floor", "Other")
NUM_CLASSES = len(CLASSES)
CLASS_ID = {name: i for i, name in enumerate(CLASSES)}
FLOOR_CLASS = CLASS_ID["Floor"]
OTHER_CLASS = CLASS_ID["Other"]

MOVABLE_RECEPTACLES = frozenset({"Bowl", "Box", "Cup", "Mug", "Plate", "Pan", "Pot"})
OPENABLE = frozenset({"Fridge", "Cabinet", "Microwave", "Drawer", "Safe", "Box"})
# What the simulator lets you open: ALFRED's six plus the laptop (THOR opens and closes it).
OPENABLE_SIM = OPENABLE | {"Laptop"}
RECEPTACLES = frozenset(RECEPTACLE_OBJECTS)
# THOR's PutObject is more permissive than ALFRED's goal table: general-purpose receptacles take
# any pickupable (experts put knives in fridges and cabinets); these keep their own lists.
SPECIFIC_RECEPTACLES = frozenset({"CoffeeMachine", "Toaster", "StoveBurner", "TowelHolder",
                                  "HandTowelHolder", "ToiletPaperHanger", "LaundryHamper",
                                  "Cup", "Mug", "Bowl", "Plate", "Pan", "Pot", "TVStand"})
PICKUPABLE = frozenset().union(*RECEPTACLE_OBJECTS.values())
# ToggleObjectOn/Off targets: lamps (the look task), the microwave (heat) and the faucet (clean).
TOGGLEABLE_ALL = TOGGLEABLE | {"Microwave", "Faucet", "CoffeeMachine", "Toaster", "Television",
                               "Laptop"}
SLICEABLE_ALL = SLICEABLE
KNIVES = frozenset({"Knife", "ButterKnife"})
BASINS = frozenset({"SinkBasin", "BathtubBasin"})
# A microwave's plate lifts what is put in: the things ALFRED's episodes start with inside one
# stand a median 0.1 m above its box's floor (docs/alfred_scenes.md).
PUT_LIFT = {"Microwave": 0.1}

# The map classes by kind, for the map mIoU per group (issue 22): what the agent picks up
# ("small": the pickupable classes, a cell or two each), furniture and other receptacles it
# puts into or onto ("large"), fixed things neither ("fixtures": the lamps and the faucet),
# Floor, and Other (walls and everything outside the 85 interest objects).
SMALL_CLASSES = tuple(i for i, c in enumerate(INTEREST_OBJECTS) if c in PICKUPABLE)
LARGE_CLASSES = tuple(i for i, c in enumerate(INTEREST_OBJECTS)
                      if c in RECEPTACLES and c not in PICKUPABLE)
MAP_GROUPS = {"small": SMALL_CLASSES, "large": LARGE_CLASSES,
              "fixtures": tuple(i for i in range(len(INTEREST_OBJECTS))
                                if i not in SMALL_CLASSES and i not in LARGE_CLASSES),
              "floor": (FLOOR_CLASS,), "other": (OTHER_CLASS,)}

TASK_TYPES = (
    "pick_and_place_simple",
    "pick_two_obj_and_place",
    "look_at_obj_in_light",
    "pick_clean_then_place_in_recep",
    "pick_heat_then_place_in_recep",
    "pick_cool_then_place_in_recep",
    "pick_and_place_with_movable_recep",
)
TASK_ID = {name: i for i, name in enumerate(TASK_TYPES)}

assert NUM_CLASSES == 87 and len(ALFRED_OBJECTS) == 108 and len(RECEPTACLE_OBJECTS) == 36


def class_of_type(type_name: str) -> int:
    """The map/image class (0..86) an ALFRED type is seen as."""
    if type_name in CLASS_ID:
        return CLASS_ID[type_name]
    return FLOOR_CLASS if type_name == "Floor" else OTHER_CLASS


@functools.lru_cache(maxsize=None)
def type_tables() -> dict[str, np.ndarray]:
    """Lookup arrays indexed by sim type id (cached; convert with jnp.asarray where needed).

    `can_contain[r, o]` is ALFRED's receptacle compatibility (receptacle type r accepts type o);
    `can_put` is what the PutObject action accepts (THOR's looser rule, see SPECIFIC_RECEPTACLES).
    """
    n = NUM_SIM_TYPES

    def flag(names):
        return np.array([t in names for t in SIM_TYPES], dtype=bool)

    can_contain = np.zeros((n, n), dtype=bool)
    for rec, objs in RECEPTACLE_OBJECTS.items():
        for o in objs:
            can_contain[TYPE_ID[rec], TYPE_ID[o]] = True
    can_put = can_contain.copy()
    for rec in RECEPTACLES - SPECIFIC_RECEPTACLES:
        can_put[TYPE_ID[rec]] |= flag(PICKUPABLE)
    slice_type = np.full(n, -1, dtype=np.int32)
    for whole, piece in SLICE_OF.items():
        slice_type[TYPE_ID[whole]] = TYPE_ID[piece]
    return {
        "class_of": np.array([class_of_type(t) for t in SIM_TYPES], dtype=np.int32),
        "pickupable": flag(PICKUPABLE),
        "receptacle": flag(RECEPTACLES),
        "openable": flag(OPENABLE_SIM),
        "toggleable": flag(TOGGLEABLE_ALL),
        "sliceable": flag(SLICEABLE_ALL),
        "heatable": flag(HEATABLE),
        "coolable": flag(COOLABLE),
        "cleanable": flag(CLEANABLE),
        "knife": flag(KNIVES),
        "movable_receptacle": flag(MOVABLE_RECEPTACLES),
        "can_contain": can_contain,   # ALFRED's goal table
        "can_put": can_put,           # what PutObject accepts
        "slice_type": slice_type,
        "put_lift": np.array([PUT_LIFT.get(t, 0.0) for t in SIM_TYPES], np.float32),
    }
