"""One loader for every config class: Config.load, choices, malformed YAML, the thin public delegations."""

from dataclasses import dataclass
from pathlib import Path

import pytest

from aca_gym.config import Config, param
from aca_gym.constants import GRAVITY
from aca_gym.scenario import ScenarioConfig
from aca_gym.shield_config import ModelConfig, ShieldConfig, load_model_config, load_shield_config
from aca_gym.train_config import PPOConfig, SACConfig, TD3Config, load_train_config
from aca_gym.vehicle import VehicleConfig

CLASSES = [ScenarioConfig, VehicleConfig, ShieldConfig, ModelConfig, PPOConfig]
NAMES = {
    ScenarioConfig: "paper_edge",
    VehicleConfig: "crazyflie",
    ShieldConfig: "paper",
    ModelConfig: "crazyflie",
    PPOConfig: "ppo",
}


@pytest.mark.parametrize("cls", CLASSES)
def test_load_accepts_instance_mapping_name_and_path(cls):
    by_name = cls.load(NAMES[cls])
    assert cls.load(by_name) is by_name
    assert cls.load(by_name.to_dict()) == by_name
    path = Path(__file__).parents[1] / "configs" / cls.config_kind / f"{NAMES[cls]}.yaml"
    assert cls.load(str(path)) == by_name
    assert cls.load(path) == by_name


def test_load_none_gives_the_bundled_default_or_the_field_defaults():
    assert ScenarioConfig.load(None) == ScenarioConfig.load("default")
    assert ShieldConfig.load(None) == ShieldConfig.load("default")
    assert VehicleConfig.load(None) == VehicleConfig.load("ardrone2")
    assert SACConfig.load(None) == SACConfig.load("sac") and SACConfig.load(None).algo == "sac"
    assert ModelConfig.load(None) == ModelConfig()


def test_load_rejects_other_types_and_unknown_names():
    with pytest.raises(TypeError, match="ShieldConfig.load needs a ShieldConfig"):
        ShieldConfig.load(3.5)
    with pytest.raises(TypeError, match="ScenarioConfig.load needs"):
        ScenarioConfig.load(VehicleConfig())
    with pytest.raises(ValueError, match="unknown scenario 'nowhere'; available: .*default"):
        ScenarioConfig.load("nowhere")
    with pytest.raises(ValueError, match="does not exist"):
        VehicleConfig.load("/no/such/file.yaml")


def test_thin_delegations_agree_with_load():
    assert load_shield_config(None) == ShieldConfig.load("default")
    assert load_shield_config({"tau": 1.0}).tau == 1.0
    assert load_model_config("ardrone2") == ModelConfig.load("ardrone2")
    assert load_train_config("td3") == TD3Config.load(None)
    assert load_train_config("ppo", batch_size=32).batch_size == 32
    with pytest.raises(ValueError, match="PPOConfig: unknown key 'n_env'"):
        load_train_config("ppo", n_env=4)


@pytest.mark.parametrize(
    "text, line",
    [
        ("tau: 1.0\nmargin: [1, 2\nnormal: facet\n", 3),
        ("tau: 1.0\n  margin: 2\n", 2),
        ("tau: 1.0\nmargin: 0.1\n\tfallback: last\n", 3),
        ("tau: 'open\n", 2),
    ],
)
@pytest.mark.parametrize("cls", [ShieldConfig, ScenarioConfig])
def test_malformed_yaml_is_one_line_naming_file_and_line(tmp_path, cls, text, line):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(ValueError) as info:
        cls.load(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(f"{path}, line {line}, column ")
    assert "malformed YAML" in message
    assert info.value.__suppress_context__ and info.value.__cause__ is None


def test_top_level_list_names_the_file(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match=r"list.yaml: expected a mapping at the top level, got list"):
        VehicleConfig.load(path)


@dataclass(frozen=True)
class _Mode(Config):
    mode: str = param("a", choices=("a", "b"), doc="which way")
    level: int = param(1, choices=(1, 2, 4), unit="-", doc="a level")


def test_choices_are_validated_and_described():
    assert _Mode(mode="b", level=4).level == 4
    with pytest.raises(ValueError, match=r"_Mode.mode = 'c' must be one of 'a', 'b'"):
        _Mode.load({"mode": "c"})
    with pytest.raises(ValueError, match=r"_Mode.level = 3 must be one of 1, 2, 4"):
        _Mode(level=3)
    assert "{a, b}" in _Mode.describe() and "{1, 2, 4}" in _Mode.describe()


@pytest.mark.parametrize(
    "cls, field, value",
    [
        (ShieldConfig, "constraint_time", "middle"),
        (ShieldConfig, "normal", "random"),
        (ShieldConfig, "margin_mode", "grow"),
        (ShieldConfig, "fallback", "pray"),
        (PPOConfig, "algo", "sac"),
        (PPOConfig, "policy", "CnnPolicy"),
    ],
)
def test_choice_fields_of_the_bundled_configs(cls, field, value):
    with pytest.raises(ValueError, match=rf"{cls.__name__}.{field} = '{value}' must be one of"):
        cls.load({field: value})
    assert "{" in cls.describe()


def test_model_gravity_defaults_to_the_shared_constant():
    assert ModelConfig().gravity == GRAVITY


def test_yaml_floats_without_a_decimal_point_are_numbers(tmp_path):
    """YAML 1.1 (PyYAML) reads 2e-06 as a string; a vehicle's inertia written so was a TypeError (red team 11)."""
    from aca_gym.config import load_yaml
    from aca_gym.vehicle import VehicleConfig

    path = tmp_path / "v.yaml"
    path.write_text("a: 2e-06\nb: [1E3, -3e+2, 7]\nc: '2e-06'\nd: 1.5e-3\n", encoding="utf-8")
    assert load_yaml(path) == {"a": 2e-06, "b": [1000.0, -300.0, 7], "c": "2e-06", "d": 0.0015}
    data = VehicleConfig.load("crazyflie").to_dict()
    lines = [f"{k}: {v}" for k, v in data.items() if k not in ("inertia", "sensor")]
    lines.append("inertia: [2e-05, 2e-05, 3e-05]")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    assert VehicleConfig.load(str(path)).inertia[0] == 2e-05
