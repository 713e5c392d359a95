"""Named object sets of the thesis: test, robot validation, exploration, training, excluded.

:data:`TEST_SET_YCB` (thesis Fig 4.5 mapped to YCB, 12 objects, never used for training),
:data:`ROBOT_VALIDATION_SET` (Fig 4.21 with the masses of Table 4.6), :data:`EXPLORATION_SET`
(the default set of the exploration benchmarks), :data:`EXCLUDED_YCB` (unsuitable for the
ARMAR-6 hand) and :data:`TRAINING_SET_YCB` (every other YCB object).
"""

from collections.abc import Mapping
from types import MappingProxyType

from vhdrake.objects.model import ObjectModel
from vhdrake.objects.registry import ObjectSpec, load_spec
from vhdrake.objects.ycb import ycb_names

# Thesis test set (Fig 4.5) mapped to YCB. Never part of any training set.
TEST_SET_YCB = (
    "035_power_drill",
    "013_apple",
    "057_racquetball",
    "009_gelatin_box",
    "006_mustard_bottle",
    "021_bleach_cleanser",
    "022_windex_bottle",
    "003_cracker_box",
    "005_tomato_soup_can",
    "004_sugar_box",
    "010_potted_meat_can",
    "002_master_chef_can",
)

# Robot validation set (Fig 4.21) with the masses of Table 4.6. The non-YCB objects are
# approximated by primitives of plausible size (our choice; the thesis gives no dimensions).
ROBOT_VALIDATION_SET: Mapping[str, ObjectSpec] = MappingProxyType(
    {
        "aluminum_profile": ObjectSpec(
            name="l_profile",
            mass=1.2,
            params={"leg_y": [0.045], "leg_z": [0.045], "thickness": [0.01], "length": [0.30]},
        ),
        "hammer": ObjectSpec(name="048_hammer", mass=0.8),
        "multimeter": ObjectSpec(name="box", mass=0.4, params={"size": [0.09, 0.18, 0.05]}),
        "screw_box": ObjectSpec(name="box", mass=0.4, params={"size": [0.12, 0.20, 0.06]}),
        "power_drill": ObjectSpec(name="035_power_drill", mass=0.9),
        "cutter": ObjectSpec(name="037_scissors", mass=0.3),
        "pliers": ObjectSpec(name="042_adjustable_wrench", mass=0.3),
        "spray_bottle": ObjectSpec(name="022_windex_bottle", mass=0.2),
    }
)
_VALIDATION_YCB = tuple(s.name for s in ROBOT_VALIDATION_SET.values() if s.name[0].isdigit())

# Default exploration set: varied YCB shapes (none from the test set) plus simple primitives.
EXPLORATION_SET = (
    "007_tuna_fish_can",
    "008_pudding_box",
    "011_banana",
    "012_strawberry",
    "014_lemon",
    "015_peach",
    "016_pear",
    "017_orange",
    "018_plum",
    "019_pitcher_base",
    "024_bowl",
    "025_mug",
    "026_sponge",
    "036_wood_block",
    "038_padlock",
    "040_large_marker",
    "043_phillips_screwdriver",
    "050_medium_clamp",
    "054_softball",
    "055_baseball",
    "056_tennis_ball",
    "061_foam_brick",
    "065-f_cups",
    "073-d_lego_duplo",
    "077_rubiks_cube",
    "box",
    "sphere",
    "cylinder",
)

# YCB objects unsuitable for table-top grasping with the ARMAR-6 hand (kept out of training).
EXCLUDED_YCB = {
    "028_skillet_lid": "flat 27 cm disc",
    "029_plate": "flat 26 cm disc",
    "059_chain": "deformable in reality, 31 cm",
    "062_dice": "1.7 cm, far below hand scale",
    "072-a_toy_airplane": "26 cm multi-part assembly",
    "073-g_lego_duplo": "30 cm flat assembly",
}


def _training_set() -> tuple[str, ...]:
    held_out = set(TEST_SET_YCB) | set(_VALIDATION_YCB) | set(EXCLUDED_YCB)
    return tuple(n for n in ycb_names() if n not in held_out)


# YCB objects for training the grasp metric: all minus test, robot-validation and excluded.
TRAINING_SET_YCB = _training_set()


def robot_validation_objects(**kwargs) -> dict[str, ObjectModel]:
    """The robot validation set (Fig 4.21, masses of Table 4.6) loaded by label."""
    return {label: load_spec(spec, **kwargs) for label, spec in ROBOT_VALIDATION_SET.items()}
