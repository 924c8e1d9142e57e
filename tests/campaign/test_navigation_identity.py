"""The navigation settings are part of a campaign's identity and of what its cases fly.

Expected values and their sources: a campaign's identity is the SHA-256 of the canonical text of
everything that decides its results (docs/design.md, "One gain set, identity by content"); the
filter setting changes the landings (docs/navigation.md: the scalar filters keep the 2 deg
attitude error the ESKF estimates), so two campaigns that differ only in it are two campaigns.
"""

from __future__ import annotations

import dataclasses

from marsbrake.gnc.navigation import NavigationConfig
from marsbrake.gnc.navigation_config import DEFAULT_NAVIGATION
from marsbrake.sim.campaign.case import fly_case
from marsbrake.sim.campaign.config import CampaignConfig
from marsbrake.studies.cli import main

SCALAR = dataclasses.replace(NavigationConfig.default(), filter="scalar")


def test_navigation_is_part_of_the_identity_and_round_trips():
    eskf, scalar = CampaignConfig(n=4, seed=1), CampaignConfig(n=4, seed=1, navigation=SCALAR)
    assert eskf.hash != scalar.hash
    again = CampaignConfig.from_dict(scalar.to_dict())
    assert again.navigation == SCALAR and again.hash == scalar.hash


def test_cases_fly_the_campaign_navigation():
    eskf, scalar = CampaignConfig(n=4, seed=1), CampaignConfig(n=4, seed=1, navigation=SCALAR)
    a, b = fly_case(eskf, 0), fly_case(scalar, 0)
    assert a.nav_velocity_error_m_s != b.nav_velocity_error_m_s


def test_bad_navigation_file_exits_2_before_any_flight(tmp_path, capsys):
    bad = tmp_path / "nav.toml"
    text = DEFAULT_NAVIGATION.read_text()
    bad.write_text(text.replace('filter = "eskf"', 'filter = "eskf"\nfilter_gain = 1.0'))
    out = tmp_path / "run"
    assert main(["montecarlo", "--n", "2", "--navigation", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "filter_gain" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert main(["montecarlo", "--n", "2", "--navigation", str(tmp_path / "none.toml"),
                 "--out", str(out)]) == 2
