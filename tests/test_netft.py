"""The Net F/T driver (RDT over UDP) against the emulated box on a loopback port."""

import time

import numpy as np
import pytest

from clasp_cli.devices.hw.netft import NetFT, read_calibration
from clasp_cli.errors import DeviceError
from clasp_cli.sim.emulators.netft_box import NetFTBox

WRENCH = np.array([0.1, -0.2, 1.5, 0.001, 0.0, -0.002])


@pytest.fixture()
def box():
    b = NetFTBox(lambda: WRENCH, rate_hz=500, counts_per_force=1_000_000, counts_per_torque=1_000_000)
    yield b
    b.close()


@pytest.fixture()
def sensor(box, tmp_path):
    s = NetFT(box.host, read_calibration(str(box.netftapi2_xml(tmp_path))), port=box.port, timeout_s=0.3)
    yield s
    s.close()


def test_calibration_comes_from_the_box_file(tmp_path):
    (tmp_path / "a.xml").write_text("<netft><cfgcpf>1000000</cfgcpf><cfgcpt>2000</cfgcpt></netft>")
    cal = read_calibration(str(tmp_path / "a.xml"))
    assert cal.counts_per_force == 1e6 and cal.counts_per_torque == 2000
    (tmp_path / "b.xml").write_text("<netft><cfgcpf>1</cfgcpf></netft>")
    with pytest.raises(DeviceError, match="cfgcpt"):
        read_calibration(str(tmp_path / "b.xml"))


def test_streaming_in_si_units_and_the_software_bias(sensor):
    s = sensor.read()
    assert np.allclose(s.force_n, WRENCH[:3], atol=1e-6) and np.allclose(s.torque_nm, WRENCH[3:], atol=1e-6)
    sensor.bias()
    time.sleep(0.05)
    later = [sensor.read() for _ in range(20)][-1]
    assert np.allclose(later.force_n, 0, atol=1e-6)


def test_lost_datagrams_are_counted(box, sensor):
    box.drop_every = 5
    for _ in range(100):
        sensor.read()
    assert 15 <= sensor.lost <= 25  # one in five of ~120 sent


def test_a_silent_box_and_a_bad_status_are_clear_errors(box, sensor):
    sensor.read()
    box.status = 0x80010000
    with pytest.raises(DeviceError, match="status 0x80010000"):
        for _ in range(50):
            sensor.read()
    box.status = 0
    for _ in range(5):  # a datagram the box sent before its status cleared may still be queued
        try:
            sensor.read()
            break
        except DeviceError:
            continue
    box.silent = True
    with pytest.raises(DeviceError, match="sent nothing"):
        for _ in range(50):
            sensor.read()
    assert not sensor.streaming  # the stream was stopped


def test_force_sweep_through_the_drivers_on_emulated_devices(tmp_path):
    """The emulated sweep: gripper on the Dynamixel emulator, Fz through the Net F/T emulator,
    the bench behind both; the slope lands in SPEC 6's range, and hw asks for its devices."""
    import json

    from click.testing import CliRunner

    from clasp_cli.cli.main import cli

    res = CliRunner().invoke(
        cli,
        [
            "force",
            "sweep",
            "--backend",
            "emulated",
            "--diameters",
            "30",
            "--offsets",
            "10,20",
            "--reps",
            "2",
            "--out",
            str(tmp_path / "s"),
            "--json",
        ],
        catch_exceptions=False,
    )
    s = json.loads(res.stdout)
    assert 0.09 <= s["slope_n_per_ma"]["30"] <= 0.16
    again = CliRunner().invoke(cli, ["force", "analyze", str(tmp_path / "s"), "--out", str(tmp_path / "a"), "--json"])
    # trials.csv keeps Fz to 1e-5 N and time to 0.1 ms: the fit on the file agrees to that
    assert json.loads(again.stdout)["slope_n_per_ma"]["30"] == pytest.approx(s["slope_n_per_ma"]["30"], rel=1e-4)
    hw = CliRunner().invoke(cli, ["force", "sweep", "--backend", "hw"])
    assert hw.exit_code != 0
