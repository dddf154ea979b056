"""Scene parameters: the named suite, validation and overrides."""

from __future__ import annotations

import pytest

from balloon_cli.errors import BalloonError
from balloon_cli.synth import SCENES, Scene, SceneError, get_scene, scene_names


def test_suite_has_the_named_scenes_in_a_stable_order():
    assert scene_names()[:4] == ("clean", "occlusion", "crossing", "white-wall")
    assert set(scene_names()) >= {"clean", "occlusion", "crossing", "white-wall"}
    seeds = [s.seed for s in SCENES.values()]
    assert len(set(seeds)) == len(seeds)  # each scene is its own seeded parameter set
    for name, scene in SCENES.items():
        assert scene.name == name and scene.description


def test_each_scene_has_its_ingredient_switched_on():
    assert SCENES["clean"].occluders == 0 and SCENES["clean"].distractors == 0
    assert SCENES["clean"].crossings == 0
    assert SCENES["occlusion"].occluders > 0 and SCENES["occlusion"].occluder_size > 1.3
    assert SCENES["crossing"].crossings > 0 and SCENES["crossing"].distractors > 0
    assert SCENES["white-wall"].background == "white-wall"
    assert SCENES["white-wall"].green_cast > SCENES["clean"].green_cast


def test_unknown_scene_names_the_valid_choices():
    with pytest.raises(SceneError) as info:
        get_scene("nope")
    assert isinstance(info.value, BalloonError)
    assert str(info.value) == ("unknown scene 'nope' (valid scenes: "
                               + ", ".join(scene_names()) + ")")


def test_overrides_apply_and_none_is_ignored():
    base = get_scene("occlusion")
    scene = get_scene("occlusion", seed=9, occluders=None, noise=0.0, size="hqvga")
    assert scene.seed == 9 and scene.noise == 0.0 and scene.occluders == base.occluders
    assert scene.size == "HQVGA" and scene.resolution_wh == (240, 160)
    assert get_scene("clean").resolution_wh == (320, 240)
    assert scene.replace() == scene


@pytest.mark.parametrize("changes, message", [
    ({"size": "VGA"}, "unknown size 'VGA' (valid: QVGA, HQVGA)"),
    ({"background": "moon"}, "unknown background 'moon' (valid: arena, white-wall, plain)"),
    ({"target_colour": "pink"}, "unknown target colour 'pink' (valid: green, purple, red, blue)"),
    ({"occluder_kinds": ("hand", "foot")},
     "unknown occluder kind 'foot' (valid: hand, pole, board, balloon)"),
    ({"noise": -1.0}, "noise must be in 0..30, got -1.0"),
    ({"seed": -3}, "seed must be an integer >= 0, got -3"),
    ({"distractors": 2, "distractor_colours": ()}, "distractors need at least one distractor "
                                                   "colour"),
    ({"wobble": 1}, "unknown scene parameter 'wobble'"),
])
def test_invalid_parameters_are_rejected_with_a_clear_message(changes, message):
    with pytest.raises(SceneError) as info:
        Scene().replace(**changes)
    assert str(info.value) == message


def test_to_dict_is_plain():
    data = get_scene("arena").to_dict()
    assert data["name"] == "arena" and isinstance(data["occluder_kinds"], list)
    assert Scene(**{**data, "occluder_kinds": tuple(data["occluder_kinds"]),
                    "distractor_colours": tuple(data["distractor_colours"])}) == get_scene("arena")
