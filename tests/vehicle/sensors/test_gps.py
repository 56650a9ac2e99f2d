import numpy as np
import pytest

from skytwin.core.measurements import BodyState
from skytwin.core.scenario import GpsConfig, GpsFaultConfig, Origin, Window, stream_rng
from skytwin.vehicle.sensors.gps import FIX_3D, GpsModel, fix_to_enu
from skytwin.vehicle.sensors.sky import BuildingFootprint, BuildingSkyMask


def _state(t, p=(0.0, 0.0, 5.0)):
    return BodyState(t, np.asarray(p, float), np.zeros(3), [1, 0, 0, 0], np.zeros(3))


def _errors(model, origin, n, p=(0.0, 0.0, 5.0)):
    out, eph, epv = [], [], []
    for k in range(n):
        fix = model.fix(_state(float(k), p))
        out.append(fix_to_enu(fix, origin) - np.asarray(p))
        eph.append(fix.eph_m)
        epv.append(fix.epv_m)
    return np.array(out), np.array(eph), np.array(epv)


def test_noise_free_fix_round_trips_through_wgs84():
    origin = Origin()
    model = GpsModel(GpsConfig(), origin, stream_rng(0, "gps0"), noise=False)
    fix = model.fix(_state(0.0, (12.0, -7.0, 3.0)))
    np.testing.assert_allclose(fix_to_enu(fix, origin), [12.0, -7.0, 3.0], atol=1e-6)
    assert fix.fix_type == FIX_3D and fix.num_sats == GpsConfig().num_satellites


def test_error_statistics_match_reported_eph_and_epv():
    """Over 2 h of 1 Hz fixes (≈ 120 bias correlation times) error/eph has unit σ per axis."""
    origin = Origin()
    model = GpsModel(GpsConfig(), origin, stream_rng(3, "gps0"))
    err, eph, epv = _errors(model, origin, 7200)
    z = err / np.column_stack([eph, eph, epv])
    np.testing.assert_allclose(z.std(axis=0), 1.0, rtol=0.15)
    assert np.abs(z.mean(axis=0)).max() < 0.3
    # vertical is worse than horizontal, and the horizontal figure is the data sheet's 2.5 m CEP
    assert epv.mean() > eph.mean()
    cep = np.median(np.hypot(err[:, 0], err[:, 1]))
    assert cep == pytest.approx(2.5, rel=0.2)


def test_error_is_correlated_in_time():
    origin = Origin()
    err, _, _ = _errors(GpsModel(GpsConfig(), origin, stream_rng(4, "gps0")), origin, 2000)
    e = err[:, 0] - err[:, 0].mean()
    lag1 = np.dot(e[1:], e[:-1]) / np.dot(e, e)
    assert lag1 > 0.7  # 90 % of the variance is a 60-s Gauss–Markov


def test_faults_appear_exactly_in_their_windows_and_not_in_eph():
    faults = [GpsFaultConfig(kind="ramp", axis="east", t_start_s=10.0, t_end_s=20.0, magnitude=0.5),
              GpsFaultConfig(kind="step", axis="x", t_start_s=30.0, t_end_s=40.0, magnitude=10.0)]
    origin = Origin()
    clean = GpsModel(GpsConfig(), origin, stream_rng(7, "gps0"))
    faulty = GpsModel(GpsConfig(faults=faults), origin, stream_rng(7, "gps0"))
    for k in range(50):
        t = float(k)
        a, b = clean.fix(_state(t)), faulty.fix(_state(t))
        delta = fix_to_enu(b, origin) - fix_to_enu(a, origin)
        expected = 0.5 * (t - 10.0) if 10.0 <= t < 20.0 else (10.0 if 30.0 <= t < 40.0 else 0.0)
        np.testing.assert_allclose(delta, [expected, 0.0, 0.0], atol=1e-6)
        assert a.eph_m == b.eph_m and a.epv_m == b.epv_m and a.hdop == b.hdop


def test_outages_give_no_fix_and_do_not_shift_the_other_fixes():
    origin = Origin()
    plain = GpsModel(GpsConfig(), origin, stream_rng(2, "gps0"))
    gapped = GpsModel(GpsConfig(outages=[Window(t_start_s=5.0, t_end_s=8.0)]), origin, stream_rng(2, "gps0"))
    for k in range(12):
        a, b = plain.fix(_state(float(k))), gapped.fix(_state(float(k)))
        if 5 <= k < 8:
            assert b is None
        else:
            assert b == a


def test_buildings_hide_satellites_and_raise_hdop_and_eph():
    origin = Origin()
    # a street canyon: two 30 m blocks 6 m either side of the antenna
    canyon = [BuildingFootprint.box((-9.0, 0.0), (6.0, 200.0), 30.0),
              BuildingFootprint.box((9.0, 0.0), (6.0, 200.0), 30.0)]
    open_model = GpsModel(GpsConfig(), origin, stream_rng(9, "gps0"))
    canyon_model = GpsModel(GpsConfig(), origin, stream_rng(9, "gps0"), sky=canyon)
    a, b = open_model.fix(_state(0.0, (0, 0, 2))), canyon_model.fix(_state(0.0, (0, 0, 2)))
    if b is None:  # everything hidden is also a legitimate outcome; then there must be fewer than 3 satellites
        assert canyon_model.sky_state(0.0, np.array([0, 0, 2.0]))[0] < 3
        return
    assert b.num_sats < a.num_sats
    assert b.hdop > a.hdop and b.eph_m > a.eph_m


def test_building_mask_geometry():
    mask = BuildingSkyMask([BuildingFootprint.box((10.0, 0.0), (2.0, 2.0), 10.0)])
    east, north = np.pi / 2, 0.0
    # building 9 m east, 10 m tall, antenna at 1 m: blocks east below atan(9/9)=45°, not north
    blocked = mask(np.array([0.0, 0.0, 1.0]), np.array([east, east, north]), np.radians([30.0, 60.0, 30.0]))
    assert blocked.tolist() == [True, False, False]


def test_same_seed_same_fixes():
    origin = Origin()
    a = [GpsModel(GpsConfig(), origin, stream_rng(5, "gps0")).fix(_state(float(k))) for k in range(3)]
    b = [GpsModel(GpsConfig(), origin, stream_rng(5, "gps0")).fix(_state(float(k))) for k in range(3)]
    assert a == b


def test_reported_sigma_scale_changes_what_the_receiver_says_not_its_error():
    origin = Origin()
    honest = GpsModel(GpsConfig(), origin, stream_rng(5, "gps0"))
    modest = GpsModel(GpsConfig(reported_sigma_scale=0.5), origin, stream_rng(5, "gps0"))
    err_a, eph_a, epv_a = _errors(honest, origin, 50)
    err_b, eph_b, epv_b = _errors(modest, origin, 50)
    np.testing.assert_allclose(err_b, err_a, atol=1e-6)
    np.testing.assert_allclose(eph_b, 0.5 * eph_a)
    np.testing.assert_allclose(epv_b, 0.5 * epv_a)
