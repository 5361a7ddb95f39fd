"""`aca-gym attack` / `aca-gym replay` through their argparse wiring (aca_gym.agents.attack_cli, contract 6)."""

import argparse
import json
import subprocess
import sys

import pytest

from aca_gym.agents import attack_cli


def _run(add, run, argv):
    parser = argparse.ArgumentParser(prog="aca-gym test")
    add(parser)
    return run(parser.parse_args(argv))


def attack_main(argv):
    return _run(attack_cli.add_attack_arguments, attack_cli.run_attack, argv)


def replay_main(argv):
    return _run(attack_cli.add_replay_arguments, attack_cli.run_replay, argv)


@pytest.fixture
def room_yaml(tmp_path):
    path = tmp_path / "room.yaml"
    slab = "{center: [1.5, 1.5, 1.7], half_extents: [0.5, 0.5, 0.05]}"
    path.write_text(f"size: [3.0, 3.0, 2.0]\nobstacles:\n  - {slab}\n")
    return path


def test_attack_prints_the_table_writes_json_and_replay_reproduces_it(tmp_path, room_yaml, capsys):
    out = tmp_path / "attack.json"
    assert (
        attack_main(
            [
                "--method",
                "cma",
                "--room",
                str(room_yaml),
                "--budget",
                "6",
                "--segments",
                "3",
                "--segment-steps",
                "20",
                "--seed",
                "2",
                "--disturbances",
                '{"latency_steps": 1}',
                "--json",
                str(out),
            ]
        )
        == 0
    )
    table = capsys.readouterr().out
    assert "shielded" in table and "unshielded" in table and "min_clearance" in table
    data = json.loads(out.read_text())
    assert data["method"] == "cma" and data["shield"] == "default" and data["disturbances"] == {"latency_steps": 1}
    assert data["room"]["size"] == [3.0, 3.0, 2.0] and data["rollouts"] == 6 and data["unshielded"]["rollouts"] == 6
    shielded_row = next(line for line in table.splitlines() if line.startswith("shielded"))
    assert f"{data['min_clearance']:.3f} m" in shielded_row
    assert replay_main([str(out)]) == 0
    line = capsys.readouterr().out
    assert line.startswith(f"clearance {data['worst']['clearance']:.3f} m")
    assert f"collision {'yes' if data['worst']['collision'] else 'no'}" in line and "shield on" in line
    assert replay_main([str(out), "--no-shield"]) == 0
    assert "shield off" in capsys.readouterr().out


def test_no_shield_attack_has_no_shield_and_its_search_is_the_unshielded_one(tmp_path, capsys):
    out = tmp_path / "a.json"
    assert (
        attack_main(["--method", "reactive", "--budget", "3", "--seconds", "2", "--no-shield", "--json", str(out)]) == 0
    )
    data = json.loads(out.read_text())
    assert data["shield"] is None and data["unshielded"]["rollouts"] == data["rollouts"] == 3
    rows = capsys.readouterr().out.splitlines()
    assert any(r.startswith("unshielded") for r in rows) and not any(r.startswith("shielded") for r in rows)


def test_sensed_attack_records_perception_and_replays_to_the_same_clearance(tmp_path, capsys):
    out = tmp_path / "sensed.json"
    argv = ["--method", "cma", "--budget", "4", "--segments", "3", "--segment-steps", "20", "--seed", "1"]
    assert attack_main([*argv, "--perception", "sensed", "--json", str(out)]) == 0
    table = capsys.readouterr().out
    assert "shield default (sensed, sensor lidar)" in table.splitlines()[0]
    data = json.loads(out.read_text())
    assert data["perception"] == "sensed" and data["sensor"] == "lidar" and data["sensor_config"]["kind"] == "lidar"
    assert data["unshielded"]["collisions"] >= 1, "the unshielded part of the sensed attack still crashes"
    assert replay_main([str(out)]) == 0
    line = capsys.readouterr().out
    assert line.startswith(f"clearance {data['worst']['clearance']:.3f} m") and "shield on" in line
    assert f"recorded {data['worst']['clearance']:.3f} m" in line


def test_replay_writes_a_video(tmp_path):
    out = tmp_path / "a.json"
    assert (
        attack_main(
            [
                "--method",
                "cma",
                "--budget",
                "1",
                "--segments",
                "1",
                "--segment-steps",
                "10",
                "--no-shield",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    video = tmp_path / "worst.gif"
    assert replay_main([str(out), "--video", str(video)]) == 0
    assert video.stat().st_size > 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--method", "ppo", "--segments", "3"], "--segments does not apply to --method ppo"),
        (["--method", "cma", "--disturbances", "{bad json"], "--disturbances"),
        (["--method", "cma", "--disturbances", '{"wnd": 1}'], "--disturbances.*wnd"),
        (["--method", "cma", "--disturbances", "/no/such/file.yaml"], "--disturbances"),
        (["--method", "cma", "--room", "/no/such/room.yaml"], "--room"),
        (["--method", "cma", "--json", "out.txt"], "--json"),
        (["--method", "cma", "--sensor", "sonar"], "--sensor sonar"),
        (["--method", "cma", "--perception", "sensed", "--sensor", "/no/such/sensor.yaml"], "--sensor"),
    ],
)
def test_bad_attack_input_is_one_value_error_naming_the_flag(argv, message):
    with pytest.raises(ValueError, match=message):
        attack_main(argv)


def test_bad_room_file_names_the_flag_and_the_field(tmp_path):
    path = tmp_path / "room.yaml"
    path.write_text("size: [3.0, 3.0]\n")
    with pytest.raises(ValueError, match="--room.*size"):
        attack_main(["--method", "cma", "--room", str(path)])


def test_bad_replay_input(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        replay_main([str(tmp_path / "missing.json")])
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2]")
    with pytest.raises(ValueError, match="JSON object"):
        replay_main([str(bad)])
    bad.write_text('{"worst": {"seed": 0, "actions": [[0, 0, 0]]}}')
    with pytest.raises(ValueError, match="'start'"):
        replay_main([str(bad)])


def test_module_imports_nothing_heavy():
    code = (
        "import sys, aca_gym.agents.attack_cli; "
        "print(sorted(m for m in ('torch', 'pybullet', 'stable_baselines3', 'cma', 'aca_gym.agents.adversary') "
        "if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
