"""PyBullet's banner is dropped; everything else it prints, and its failures, still reach the user."""

import os

from aca_gym.envs import _pybullet


def test_banner_filter_keeps_every_other_line(capfd):
    with _pybullet._banner_filtered():
        os.write(1, b"pybullet build time: Jan 1 2025\n")
        os.write(2, b"a warning from the import\n")
    captured = capfd.readouterr()
    assert "build time" not in captured.out + captured.err
    assert "a warning from the import" in captured.err


def test_connect_quietly_restores_the_streams(capfd):
    client = _pybullet.connect_quietly(_pybullet.pybullet.DIRECT)
    _pybullet.pybullet.disconnect(client)
    os.write(1, b"stdout back\n")
    os.write(2, b"stderr back\n")
    captured = capfd.readouterr()
    assert "stdout back" in captured.out and "stderr back" in captured.err
