"""WIND_COV #231: ENU → NED at the boundary, every field a number, and a stock pymavlink peer reading what the
bridge sends over a real UDP socket; the vehicle's wind reaching a `skytwin twin serve` process."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from twin_link_helpers import free_port, make_estimates

from skytwin.core.errors import LinkError
from skytwin.core.measurements import WindEstimate
from skytwin.twin_link.bridge import AutopilotBridge
from skytwin.twin_link.mav import mavlink, mavutil
from skytwin.twin_link.options import BridgeOptions, VehicleLinkOptions
from skytwin.twin_link.vehicle import VehicleLink
from skytwin.twin_link.wind_cov import WindCovStream, wind_cov, wind_from_wind_cov

#: 2 m/s towards the east, 3 m/s towards the north, 0.5 m/s up, variances east/north/up [m²/s²]
WIND = WindEstimate(12.5, np.array([2.0, 3.0, 0.5]), np.diag([0.04, 0.09, 0.81]))


def test_enu_to_ned_and_the_accuracy_fields() -> None:
    msg = wind_cov(WIND, 491.0, 0.3, 0.1)
    assert (msg.wind_x, msg.wind_y, msg.wind_z) == pytest.approx((3.0, 2.0, -0.5))  # north, east, down
    assert msg.horiz_accuracy == pytest.approx(np.sqrt((0.04 + 0.09) / 2)) and msg.vert_accuracy == pytest.approx(0.9)
    assert (msg.var_horiz, msg.var_vert, msg.wind_alt, msg.time_usec) == pytest.approx((0.3, 0.1, 491.0, 12_500_000))
    back = wind_from_wind_cov(msg)
    assert back.wind_world == pytest.approx(WIND.wind_world) and back.t == pytest.approx(WIND.t)
    assert back.variance == pytest.approx([0.065, 0.065, 0.81])


def test_non_finite_fields_are_refused() -> None:
    with pytest.raises(LinkError, match="wind_alt"):
        wind_cov(WIND, float("nan"))
    with pytest.raises(LinkError, match="variance"):
        wind_cov(WindEstimate(1.0, np.zeros(3), np.full((3, 3), np.nan)), 400.0)


def test_variability_is_the_spread_of_the_estimates_sent() -> None:
    stream = WindCovStream(window=3)
    first = stream.message(WIND, 400.0)
    assert first.var_horiz == 0.0 and first.var_vert == 0.0  # one sample has no spread
    for east in (4.0, 6.0):
        msg = stream.message(WindEstimate(13.0, np.array([east, 3.0, 0.5]), WIND.covariance), 400.0)
    # the last three easts 2, 4, 6: σ = √(8/3); north constant; var_horiz = √((σ_e² + σ_n²)/2)
    assert msg.var_horiz == pytest.approx(np.sqrt((8.0 / 3.0) / 2.0)) and msg.var_vert == 0.0


def test_stock_pymavlink_reads_the_bridges_wind_cov_over_udp() -> None:
    """Our encoder, a real UDP socket, pymavlink's own parser (`mavutil.mavlink_connection('udpin:…')`)."""
    port = free_port()
    got: list = []

    def listen() -> None:
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            msg = conn.recv_match(type="WIND_COV", blocking=True, timeout=0.05)
            if msg is not None:
                got.append(msg)
        conn.close()

    thread = threading.Thread(target=listen)
    thread.start()
    time.sleep(0.2)
    estimates = make_estimates(46, dt=0.05)  # 2.25 s at 3 m up
    winds = [WindEstimate(e.t, WIND.wind_world, WIND.covariance) for e in estimates[::10]]
    with AutopilotBridge(BridgeOptions(url=f"udpout:127.0.0.1:{port}"), origin_altitude_m=488.0) as bridge:
        bridge.run(estimates, winds=winds)
    thread.join()
    assert 2 <= len(got) <= 3 and bridge.sent_wind == len(got)  # 1 Hz over 2.25 s
    for msg in got:
        assert msg.get_msgId() == mavlink.MAVLINK_MSG_ID_WIND_COV == 231
        assert (msg.wind_x, msg.wind_y, msg.wind_z) == pytest.approx((3.0, 2.0, -0.5))  # NED
        assert msg.wind_alt == pytest.approx(491.0, abs=0.2)  # the origin's 488 m + the estimate's 3 m up
        values = [getattr(msg, f) for f in msg.get_fieldnames()]
        assert np.isfinite(np.asarray(values, dtype=float)).all()
    stamps = np.diff([m.time_usec for m in got]) * 1e-6
    assert np.allclose(stamps, 1.0, atol=0.05)


def test_bridge_refuses_a_wind_without_the_origin_altitude() -> None:
    bridge = AutopilotBridge(BridgeOptions(url="udpout:127.0.0.1:9", shadow=True))
    with pytest.raises(LinkError, match="origin"):
        bridge.observe_wind(WIND)


def test_the_twin_process_receives_the_vehicles_wind(twin_process, key, key_file) -> None:
    """Vehicle → twin (the estimate is made on the vehicle side): `skytwin twin serve` counts it and keeps the
    latest, in ENU, in its summary."""
    port = free_port()
    twin = twin_process("--listen", f"udpin:127.0.0.1:{port}", "--lockstep", "--key", str(key_file))
    link = VehicleLink(VehicleLinkOptions(url=f"udpout:127.0.0.1:{port}", lockstep=True), key)
    flight = make_estimates(10)
    with link:
        link.run_lockstep(flight[:5])
        link.send_wind(WindEstimate(flight[4].t, WIND.wind_world, WIND.covariance), 491.0)
        link.run_lockstep(flight[5:])
    summary = twin.stop()
    assert summary["stats"]["winds"] == 1 and summary["stats"]["handler_errors"] == 0
    assert summary["wind"]["wind_enu_m_s"] == pytest.approx([2.0, 3.0, 0.5])
    assert summary["wind"]["sigma_m_s"] == pytest.approx([np.sqrt(0.065)] * 2 + [0.9], abs=1e-4)
