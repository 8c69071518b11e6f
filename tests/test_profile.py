import math

import pytest

from devices.world.config import ConfigError
from devices.world.profiles import builtin_profile_path, load_profile, resolve_profile


def test_table_one_profile_in_si(profile):
    assert profile.length_m == pytest.approx(0.20)
    assert profile.width_m == pytest.approx(0.25)
    assert profile.wheel_radius_m == pytest.approx(0.025)
    assert profile.sensor_count == 32
    assert profile.ts_s == pytest.approx(0.010)
    # 600 RPM = 10 rev/s; 10 * 2 pi * 2.5 cm = 1.5708 m/s at full duty
    assert profile.max_speed_m_s == pytest.approx(10 * 2 * math.pi * 0.025)
    assert not profile.has_noise
    lateral = profile.sensor_lateral_m()
    assert lateral[0] == pytest.approx(0.0775) and lateral[-1] == pytest.approx(-0.0775)
    assert profile.array_ahead_of_com_m == pytest.approx(0.10)


def test_real_profile_is_the_physical_robot():
    # paper-real became the robot of docs/model.md (DC motors, tyres, mass): its
    # motor lag now comes from torque and inertia, so the first-order lag is off
    real = resolve_profile("paper-real")
    assert real.dynamic and real.motor_model == "dc" and real.motor_lag_s == 0
    assert real.mu == pytest.approx(0.8) and real.mass_kg == pytest.approx(0.4)
    assert real.stall_torque_nm == pytest.approx(0.098) and real.current_limit_a == pytest.approx(
        1.0
    )
    assert real.wheel_inertia_kg_m2 == pytest.approx(2.5e-5)
    # 400 g with a 9 cm radius of gyration: I = 0.4 * 0.09^2 = 3.24e-3 kg m^2
    assert real.yaw_inertia_kg_m2 == pytest.approx(3.24e-3)
    assert real.wheel_slip == pytest.approx(0.05) and real.sensor_flip == pytest.approx(0.002)
    # a skid under the sensor board, 18 cm ahead of the axle, M 10 cm ahead and 2.5 cm up:
    # the skid carries 10 / 18 of the weight, the wheels 8 / 18 (docs/model.md)
    assert real.support == "skid" and real.skid_mu == pytest.approx(0.2)
    assert real.support_ahead_of_axle_m == pytest.approx(
        0.18
    ) and real.com_height_m == pytest.approx(0.025)
    assert real.support_share == pytest.approx(10 / 18)


def test_a_profile_without_a_support_keeps_its_meaning(tmp_path):
    """A profile written before [support] existed: the wheels carry the whole
    weight and nothing moves it (docs/model.md says so)."""
    text = builtin_profile_path("paper-real").read_text()
    start, end = text.index("[support]"), text.index("[sensors]")
    path = tmp_path / "old.toml"
    path.write_text((text[:start] + text[end:]).replace("com_height_cm = 2.5", ""))
    old = load_profile(path)
    assert old.support == "none" and old.support_share == 0 and old.skid_mu == 0
    assert old.com_height_m == 0


def test_a_caster_carries_load_without_friction(tmp_path):
    text = builtin_profile_path("paper-real").read_text()
    path = tmp_path / "caster.toml"
    path.write_text(text.replace('kind = "skid"', 'kind = "caster"').replace("mu = 0.2 ", "#"))
    caster = load_profile(path)
    assert caster.support == "caster" and caster.skid_mu == 0
    assert caster.support_share == pytest.approx(10 / 18)


def test_paper_profile_keeps_the_papers_equations(profile):
    assert not profile.dynamic and profile.motor_model == "ideal" and math.isinf(profile.mu)
    assert profile.dead_band == 0 and profile.gain_mismatch == 0
    assert profile.marker_sensors_ahead_of_axle_m == pytest.approx(0.20)
    assert profile.marker_ahead_of_com_m == pytest.approx(0.10)


def test_latency_is_read_in_ms_and_absent_is_none(tmp_path):
    assert resolve_profile("paper-real").latency_s == 0.0
    path = tmp_path / "late.toml"
    path.write_text(
        builtin_profile_path("paper-real")
        .read_text()
        .replace("[timing]", "[timing]\nlatency_ms = 12.5")
    )
    assert load_profile(path).latency_s == pytest.approx(0.0125)


def test_marker_sensors_default_to_the_arrays_row(tmp_path):
    text = builtin_profile_path().read_text().replace("marker_ahead_of_axle_cm = 20.0", "")
    path = tmp_path / "p.toml"
    path.write_text(text.replace("ahead_of_axle_cm = 20.0", "ahead_of_axle_cm = 18.0"))
    assert load_profile(path).marker_sensors_ahead_of_axle_m == pytest.approx(0.18)


def test_bad_physical_fields_name_the_field(tmp_path):
    text = builtin_profile_path("paper-real").read_text()
    cases = [
        (text.replace("mu = 0.8", "mu = 5"), r"'tyres\.mu': expected a number > 0 and <= 3, got 5"),
        (text.replace("mu = 0.8", "mu = 0"), r"'tyres\.mu': expected a number > 0"),
        (
            text.replace("mass_g = 400.0", ""),
            r"'body\.mass_g': expected a number \(field is missing",
        ),
        (
            text.replace("stall_torque_mnm = 98.0", ""),
            r"'motors\.stall_torque_mnm': expected a number \(field is missing",
        ),
        (
            text.replace("dead_band = 0.10", "dead_band = 0.7"),
            r"'motors\.dead_band': expected a number >= 0 and <= 0\.5",
        ),
        (
            text.replace("gain_mismatch = 0.04", "gain_mismatch = -0.6"),
            r"'motors\.gain_mismatch': expected a number >= -0\.5",
        ),
        (
            text.replace('model = "dc"', 'model = "stepper"'),
            r"'motors\.model': expected one of 'ideal', 'dc'",
        ),
        (
            text.replace("no_load_current_a = 0.10", "no_load_current_a = 2"),
            r"'motors\.no_load_current_a': expected less than motors\.stall_current_a \(1\.44 A\)",
        ),
        (
            text.replace("[motors]", "[motors]\nlag_ms = 20"),
            r"'motors\.lag_ms': expected 0 with model = \"dc\"",
        ),
        (text.replace("[tyres]", "[tyres]\ngrip = 1"), r"unknown field 'tyres\.grip'"),
        (
            text.replace("[timing]", "[timing]\nlatency_ms = 501"),
            r"'timing\.latency_ms': expected at most 50 sampling periods \(500 ms at ts_ms = 10\)",
        ),
        (
            text.replace("[timing]", "[timing]\nlatency_ms = -1"),
            r"'timing\.latency_ms': expected a number >= 0",
        ),
        (
            text.replace("marker_ahead_of_axle_cm = 20.0", "marker_ahead_of_axle_cm = 200"),
            r"'sensors\.marker_ahead_of_axle_cm': expected a number >= 0 and <= 100",
        ),
        (
            text.replace('kind = "skid"', 'kind = "wheel"'),
            r"'support\.kind': expected one of 'skid', 'caster'",
        ),
        (
            text.replace('kind = "skid"', ""),
            r"'support\.kind': expected a string \(field is missing",
        ),
        (
            text.replace("ahead_of_axle_cm = 18.0", "ahead_of_axle_cm = 10.0"),
            r"'support\.ahead_of_axle_cm': expected a value greater than body\.com_ahead_of_axle_cm",
        ),
        (
            text.replace("ahead_of_axle_cm = 18.0", ""),
            r"'support\.ahead_of_axle_cm': expected a number \(field is missing",
        ),
        (text.replace("mu = 0.2 ", "#"), r"'support\.mu': expected a number \(field is missing"),
        (
            text.replace("mu = 0.2 ", "mu = -0.1 "),
            r"'support\.mu': expected a number >= 0 and <= 3",
        ),
        (
            text.replace('kind = "skid"', 'kind = "caster"'),
            r"'support\.mu': expected none with kind = \"caster\"",
        ),
        (
            text.replace("com_height_cm = 2.5", "com_height_cm = -1"),
            r"'body\.com_height_cm': expected a number >= 0",
        ),
        (
            text.replace("[support]", "[support]\nwidth_cm = 3"),
            r"unknown field 'support\.width_cm'",
        ),
    ]
    for i, (body, message) in enumerate(cases):
        path = tmp_path / f"p{i}.toml"
        path.write_text(body)
        with pytest.raises(ConfigError, match=message):
            load_profile(path)


def test_bad_profiles_name_the_field(tmp_path):
    text = builtin_profile_path().read_text()
    cases = [
        (
            text.replace("count = 32", "count = 33"),
            r"'sensors\.count': expected an integer >= 1 and <= 32, got 33",
        ),
        (
            text.replace("max_rpm = 600.0", "max_rpm = -1"),
            r"'motors\.max_rpm': expected a number > 0",
        ),
        (
            text.replace('kinematics = "exact"', 'kinematics = "magic"'),
            r"'kinematics': expected one of 'exact', 'paper'",
        ),
        (
            text.replace("ahead_of_axle_cm = 20.0", "ahead_of_axle_cm = 5.0"),
            r"'sensors\.ahead_of_axle_cm'",
        ),
        (text.replace("[timing]", "[timing]\nts = 3"), r"unknown field 'timing\.ts'"),
        (
            text.replace("max_rpm = 600.0", "max_rpm = 1e12"),
            r"'motors\.max_rpm': expected a number > 0 and <= 100000",
        ),
        (
            text.replace("max_rpm = 600.0", "max_rpm = 9000"),
            r"'motors\.max_rpm': expected a top speed of at most 20 m/s, but 9000 rpm on 2\.5 cm wheels is 23\.6 m/s",
        ),
        (
            text.replace("ahead_of_axle_cm = 20.0", "ahead_of_axle_cm = 1e9"),
            r"'sensors\.ahead_of_axle_cm': expected a number > 0 and <= 100",
        ),
    ]
    for i, (body, message) in enumerate(cases):
        path = tmp_path / f"p{i}.toml"
        path.write_text(body)
        with pytest.raises(ConfigError, match=message):
            load_profile(path)
    with pytest.raises(ConfigError, match="unknown robot profile 'robby'"):
        resolve_profile("robby")
