"""``--policy PATH.zip`` loads an SB3 zip without unpickling its data entries, and names an algorithm mismatch."""

import base64
import json
import pickle
import zipfile

import numpy as np
import pytest

from aca_gym.agents.factory import make_env
from aca_gym.agents.policies import check_policy, load_policy
from aca_gym.agents.safe_load import load_model, read_model_data, zip_algo


class _Payload:
    """Unpickling this creates ``marker``: a stand-in for a stranger's code."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _save(tmp_path, algo: str):
    import stable_baselines3 as sb3

    env = make_env("default", shield=False)
    model = getattr(sb3, algo.upper())(
        "MlpPolicy", env, seed=0, device="cpu", **({"learning_starts": 0, "buffer_size": 100} if algo != "ppo" else {})
    )
    path = tmp_path / f"{algo}.zip"
    model.save(path)
    obs, _ = env.reset(seed=1)
    expected = model.predict(obs, deterministic=True)[0]
    env.close()
    return path, obs, expected


def _poison(path, out, marker):
    """Copy ``path`` to ``out`` with every pickled data entry replaced by the payload."""
    blob = base64.b64encode(pickle.dumps(_Payload(marker))).decode()
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(out, "w") as dst:
        for item in src.infolist():
            raw = src.read(item.filename)
            if item.filename == "data":
                data = json.loads(raw)
                for value in data.values():
                    if isinstance(value, dict) and ":serialized:" in value:
                        value[":serialized:"] = blob
                raw = json.dumps(data).encode()
            dst.writestr(item, raw)
    return out


@pytest.mark.parametrize("algo", ["ppo", "td3"])
def test_pickled_entries_are_never_unpickled_and_the_model_predicts_the_same(tmp_path, algo):
    import stable_baselines3 as sb3

    path, obs, expected = _save(tmp_path, algo)
    marker = tmp_path / "ran.txt"
    evil = _poison(path, tmp_path / "evil.zip", marker)
    # The payload is live: SB3's own load without custom_objects runs it.
    try:
        getattr(sb3, algo.upper()).load(str(evil), device="cpu")
    except Exception:  # noqa: BLE001 (the load may fail after the payload ran; only the marker matters)
        pass
    assert marker.exists()
    marker.unlink()
    env = make_env("default", shield=True)
    policy = load_policy(str(evil), env)
    assert not marker.exists()
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], expected)
    env.close()
    # No env: the spaces are rebuilt from the zip's JSON description, still without unpickling.
    model = load_model(evil)
    assert not marker.exists() and model.observation_space.shape == obs.shape


def test_algo_mismatch_is_named_without_loading(tmp_path):
    path, _, _ = _save(tmp_path, "td3")
    assert zip_algo(path) == "td3" and "policy_class" in read_model_data(path)
    with pytest.raises(ValueError, match=r"td3\.zip holds a TD3 model, not PPO"):
        check_policy(str(path), "ppo")
    env = make_env("default", shield=False)
    with pytest.raises(ValueError, match="holds a TD3 model, not SAC"):
        load_policy(str(path), env, algo="sac")
    env.close()


def test_a_model_for_another_action_range_is_refused(tmp_path):
    path, _, _ = _save(tmp_path, "ppo")
    with zipfile.ZipFile(path) as src:
        data = json.loads(src.read("data"))
        files = {i.filename: src.read(i.filename) for i in src.infolist()}
    data["action_space"]["high"] = "[2. 2. 2.]"
    files["data"] = json.dumps(data).encode()
    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(bad, "w") as dst:
        for name, raw in files.items():
            dst.writestr(name, raw)
    env = make_env("default", shield=False)
    with pytest.raises(ValueError, match="actions bounds"):
        load_policy(str(bad), env)
    env.close()
