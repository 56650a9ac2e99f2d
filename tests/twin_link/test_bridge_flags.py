"""`bridge` option errors name the flag and value on one line, not a pydantic dump."""

from __future__ import annotations

from twin_link_helpers import make_estimates, write_tum

from skytwin.app import cli


def test_bridge_rate_500_is_one_line_naming_the_flag(tmp_path, capsys):
    traj = write_tum(tmp_path / "t.txt", make_estimates(5))
    rc = cli.main(["bridge", "--autopilot", "udpout:127.0.0.1:9", "--rate", "500", "--trajectory", str(traj)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert err.startswith("skytwin bridge: error: --rate 500.0: ") and "50" in err
    assert "validation error" not in err and "pydantic" not in err and "For further information" not in err
