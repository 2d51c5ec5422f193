"""Scene parsing: every bad input names its source, key path and what was expected."""

import json

import pytest

import spectral_phong as sp
from spectral_phong.scene import builtin_scene_names, builtin_scene_path

MINIMAL = {
    "lights": [{"type": "point", "position": [1, 2, 3]}],
    "materials": [{"name": "m"}],
    "objects": [{"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "material": "m"}],
}


def with_change(path, value):
    data = json.loads(json.dumps(MINIMAL))
    target = data
    *parents, last = path
    for key in parents:
        target = target.setdefault(key, {}) if isinstance(key, str) else target[key]
    target[last] = value
    return data


BAD = [
    (("lights", 0, "intensity"), -1.0, "lights[0].intensity", "[0, ∞]"),
    (("lights", 0, "intensity"), float("nan"), "lights[0].intensity", "finite"),
    (("lights", 0, "position"), [0, 0], "lights[0].position", "three numbers"),
    (("lights", 0, "spectrum"), "illuminant:D66", "lights[0].spectrum", "D65"),
    (("lights", 0, "type"), "spot", "lights[0].type", "'point', 'directional'"),
    (("lights", 0, "attenuation"), {"model": "offset", "c": -1}, "lights[0].attenuation.c", "[0, ∞]"),
    (("lights", 0, "attenuation"), {"model": "foley"}, "lights[0].attenuation", "at least one"),
    (("lights", 0, "attenuation"), {"model": "offset", "c3": 1}, "lights[0].attenuation.c3", "takes c"),
    (("lights", 0, "positon"), [0, 0, 0], "lights[0].positon", "did you mean 'position'"),
    (("materials", 0, "k_d"), 1.5, "materials[0].k_d", "[0, 1]"),
    (("materials", 0, "k_s"), -0.1, "materials[0].k_s", "[0, 1]"),
    (("materials", 0, "n"), -2, "materials[0].n", "[0, ∞]"),
    (("materials", 0, "diffuse"), {"wavelengths": [500, 400], "values": [1, 1]}, "materials[0].diffuse", "increasing"),
    (("materials", 0, "diffuse"), 42, "materials[0].diffuse", "spectrum name"),
    (("objects", 0, "radius"), -1.0, "objects[0].radius", "(0, 1e+06]"),
    (("objects", 0, "radius"), 0.0, "objects[0].radius", "(0, 1e+06]"),
    (("objects", 0, "material"), "mm", "objects[0].material", "closest: m"),
    (("objects", 0, "type"), "cube", "objects[0].type", "'sphere', 'plane'"),
    (("camera", "up"), [0, 0, 0], "camera.up", "non-zero"),
    (("camera", "look_at"), [0, 0, 6], "camera", "look_at"),
    (("camera", "fov"), 180, "camera.fov", "(0, 180)"),
    (("materials", 0, "diffuse_fresnel"), True, "materials[0].diffuse_fresnel", "schlick"),
    (("render", "width"), 0, "render.width", "[1, 16384]"),
    (("render", "width"), 12.5, "render.width", "integer"),
    (("render", "method"), "magic", "render.method", "'auto', 'reference'"),
    (("render", "samples_per_pixel"), 3, "render.samples_per_pixel", "perfect square"),
    (("render", "observer"), "CIE 2006", "render.observer", "CIE 1931"),
    (("render", "adapt"), "yes", "render.adapt", "true or false"),
]


@pytest.mark.parametrize("path, value, key, expected", BAD, ids=[b[2] + ":" + str(b[1])[:12] for b in BAD])
def test_scene_error_names_key_and_expectation(path, value, key, expected):
    with pytest.raises(sp.SceneError) as error:
        sp.Scene.from_dict(with_change(path, value), source="test.toml")
    message = str(error.value)
    assert message.startswith(f"test.toml: {key}"), message
    assert expected in message, message


def test_duplicate_material_names_are_rejected():
    data = MINIMAL | {"materials": [{"name": "m"}, {"name": "m"}]}
    with pytest.raises(sp.SceneError, match=r"materials\[1\].name: material 'm' is defined twice"):
        sp.Scene.from_dict(data)


def test_scene_without_any_light_needs_a_white():
    with pytest.raises(sp.SceneError, match="render.white"):
        sp.Scene.from_dict({"materials": [{"name": "m"}]})


def test_default_white_is_the_first_light_times_intensity():
    scene = sp.Scene.from_dict(with_change(("lights", 0, "intensity"), 2.5))
    assert scene.white().integral() == pytest.approx(2.5 * sp.spectrum("illuminant:D65").integral())


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("bad.toml", "[render\nwidth = 3", "malformed TOML"),
        ("bad.json", "{\"render\": ", "malformed JSON"),
        ("bad.yaml", "render: {}", ".toml or .json"),
        ("list.json", "[1, 2]", "top level"),
    ],
)
def test_load_scene_reports_malformed_files(tmp_path, name, text, message):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(sp.SceneError, match=message) as error:
        sp.load_scene(path)
    assert str(path) in str(error.value)


def test_load_scene_missing_file(tmp_path):
    with pytest.raises(sp.SceneError, match="file not found"):
        sp.load_scene(tmp_path / "nope.toml")


def test_toml_and_json_give_the_same_scene(tmp_path):
    (tmp_path / "s.json").write_text(json.dumps(MINIMAL))
    toml = (
        '[[lights]]\ntype = "point"\nposition = [1, 2, 3]\n[[materials]]\nname = "m"\n'
        '[[objects]]\ntype = "sphere"\ncenter = [0, 0, 0]\nradius = 1.0\nmaterial = "m"\n'
    )
    (tmp_path / "s.toml").write_text(toml)
    a, b = sp.load_scene(tmp_path / "s.json"), sp.load_scene(tmp_path / "s.toml")
    assert a.objects == b.objects and a.lights[0].position == b.lights[0].position


def test_csv_spectrum_paths_resolve_relative_to_the_scene_file(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "r.csv").write_text("# name: r\nwavelength_nm,reflectance\n380,0.5\n780,0.5\n")
    data = with_change(("materials", 0, "diffuse"), "csv:data/r.csv")
    (tmp_path / "s.json").write_text(json.dumps(data))
    scene = sp.load_scene(tmp_path / "s.json")
    assert scene.materials[0].diffuse.values.tolist() == [0.5, 0.5]


def test_builtin_default_scene_is_the_lecture_grid():
    scene = sp.load_scene(builtin_scene_path("default"))
    assert "default" in builtin_scene_names()
    assert len(scene.objects) == 16
    exponents = sorted({m.shininess for m in scene.materials})
    k_s = sorted({m.k_s for m in scene.materials})
    assert len(exponents) == 4 and len(k_s) == 4
    # n rises left to right, k_s rises top to bottom.
    by_position = {(o.center[0], o.center[1]): scene.materials[o.material] for o in scene.objects}
    top_row = [by_position[(x, 1.5)].shininess for x in (-1.5, -0.5, 0.5, 1.5)]
    left_column = [by_position[(-1.5, y)].k_s for y in (1.5, 0.5, -0.5, -1.5)]
    assert top_row == sorted(top_row) and left_column == sorted(left_column)
    assert len({m.diffuse.name for m in scene.materials}) == 1


def test_unknown_builtin_scene_lists_the_known_ones():
    with pytest.raises(sp.SceneError, match="default"):
        builtin_scene_path("defualt")


@pytest.mark.parametrize("cls, field, value, key", [
    (sp.scene.Camera, "fov_deg", 180.0, "fov"), (sp.scene.RenderSettings, "samples_per_pixel", 0, "samples_per_pixel"),
    (sp.scene.Transform, "scale", 0.0, "scale"),
])
def test_dataclass_and_parser_apply_one_rule(cls, field, value, key):
    # The same rule object checks a direct construction and the scene key: one message, one bound.
    rule = sp.schema.field_rules(cls)[field]
    with pytest.raises(sp.schema.RuleError) as direct:
        cls(**{field: value})
    with pytest.raises(sp.schema.RuleError) as declared:
        rule.check(value)
    assert direct.value.key == key and str(direct.value) == str(declared.value)


def test_overrides_change_the_scene_before_it_is_validated():
    from spectral_phong.scene import Override, SceneError, load_scene

    path = builtin_scene_path("materials")
    scene = load_scene(path, ["render.width=64", "materials.gold.n=80", "materials.1.k_s=0.5",
                              "lights.1.spectrum=illuminant:FL11", "lights.0.attenuation.model=inverse_square",
                              'materials.gold.specular={ fresnel = "conductor", ior = "metal:Ag" }', "camera.position=[0, 1, 12]"])
    untouched = load_scene(path)
    assert (scene.render.width, scene.render.height) == (64, untouched.render.height)
    assert scene.materials[0].shininess == 80.0 and scene.materials[1].k_s == 0.5
    assert scene.lights[1].spectrum.name == "illuminant:FL11" and scene.lights[0].attenuation.model == "inverse_square"
    assert scene.materials[0].ior.name == "metal:Ag" and scene.camera.position == (0.0, 1.0, 12.0)
    assert untouched.materials[0].shininess == 12.0  # the file is not changed
    with pytest.raises(SceneError) as caught:
        load_scene(path, [Override("render.height=0", "--size 64x0")])
    assert str(caught.value).startswith("--size 64x0: render.height: expected an integer in [1, 16384]")
    for bad, message in [("render", "expected KEY=VALUE"), ("objects.0.radius=-1", "objects[0].radius: expected a number"),
                         ("objects.0.color=1", "unknown key 'color'"),
                         ("lights.x.intensity=1", "no lights item 'x'"), ("shadows.on=1", "unknown section 'shadows'")]:
        with pytest.raises(SceneError, match=message.replace("[", r"\[")):
            load_scene(path, [bad])
