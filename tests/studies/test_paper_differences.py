"""Issue 24 item 8: removing a named cause moves our figure towards the paper's, measured.

The figures are those of ``marsbrake study paper`` (``studies/study_paper.py``); the causes,
variants and reasoning are ``studies/paper_differences.py`` and ``docs/paper.md``, "Where ours
differs from the paper, measured". The shares below were measured with
``python -m marsbrake.studies.paper_differences`` (paper gains, default navigation, sensor noise
of seed 0, version 0.6.0: the default world, every effect on); share = (ours - ours with the
cause removed) / (ours - paper).
"""

import functools
import json
import math

import pytest

from marsbrake.studies import paper_differences as pd

# The paper's values (sec. 3.3: Vr0 = -33 m/s at separation, "of the order of 10 deg" of tilt;
# Fig. 17: 87 m; Figs. 13-16: 1.65 m/s at contact).
PAPER = {"sep_speed": 33.0, "withdrawal_L": 87.0, "worst_tilt": 10.0, "worst_vh": 1.65}
# Ours as shipped (results/tables/paper.md and the script's table), to 1 % (seed spread over 12
# noise seeds: 0.3 % of the withdrawal, 0.5 % of the tilt; the contact speed 0.41-0.51 m/s, 20 %).
OURS = {"sep_speed": 29.76, "withdrawal_L": 143.4, "worst_tilt": 13.11, "worst_vh": 0.5374}
OURS_REL = {"sep_speed": 0.01, "withdrawal_L": 0.01, "worst_tilt": 0.01, "worst_vh": 0.2}
# (figure, variant): the measured share of the gap the variant closes. Tolerance 0.05 of the
# gap: a variant that did not reach the landing (share 0), or the wrong cause, breaks it.
SHARES = {
    # the warm-up under the canopy is nearly the whole 3.2 m/s (measured 0.9616)
    ("sep_speed", "no-warmup"): 1.00,
    # ... and so is it with a 36.15 m/s canopy and the warm-up kept (measured 0.963)
    ("sep_speed", "fast-canopy"): 1.00,
    # Fig. 17 from the paper's separation state: 143.4 -> 100.7 m (measured 0.7567)
    ("withdrawal_L", "paper-state"): 0.76,
    # the same slowdown removed under the canopy: 106.7 m (measured 0.6508)
    ("withdrawal_L", "no-warmup"): 0.65,
    # 33 m/s at separation with the slowdown kept closes nearly nothing: 141.2 m (0.0403)
    ("withdrawal_L", "fast-canopy"): 0.04,
    # median tilt from the paper's separation state: 13.11 -> 10.30 deg (measured 0.9033)
    ("worst_tilt", "paper-state"): 0.90,
    # the paper's scalar navigation: 0.54 -> 1.15 m/s at contact (measured 0.5485)
    ("worst_vh", "scalar-nav"): 0.55,
    # ... which is the 2 deg attitude error's: without it 0.48 m/s (measured -0.048)
    ("worst_vh", "scalar-no-nav-error"): -0.05,
}
SHARE_TOL = 0.05
CASE = {"sep_speed": pd.WORST, "withdrawal_L": pd.WITHDRAWAL, "worst_tilt": pd.WORST,
        "worst_vh": pd.WORST}


@functools.cache
def figure(name: str, variant: str) -> float:
    case = CASE[name]
    return pd.measures(case, pd.fly_case(case, pd.VARIANTS[variant]))[name]


@pytest.mark.parametrize("name", sorted(OURS))
def test_shipped_figures_miss_the_paper_as_the_table_says(name):
    assert figure(name, "shipped") == pytest.approx(OURS[name], rel=OURS_REL[name])


@pytest.mark.parametrize(("name", "variant"), sorted(SHARES))
def test_removing_the_cause_closes_the_measured_share(name, variant):
    share = pd.share_explained(PAPER[name], figure(name, "shipped"), figure(name, variant))
    assert share == pytest.approx(SHARES[name, variant], abs=SHARE_TOL)


def test_every_cause_names_a_variant_and_a_figure():
    for c in pd.CAUSES:
        assert c.variant in pd.VARIANTS and c.figure in pd.PAPER, c
    # every figure of the paper table that ours misses by > 10 % has a cause (the script's check)
    assert {c.figure for c in pd.CAUSES} >= {"withdrawal_L", "worst_tilt", "sep_speed",
                                             "worst_vh", "worst_tcc", "fig10_vn_g",
                                             "fig10_vn_2g", "fig10_L"}


def test_paper_state_height_is_the_forecast_height():
    # h_k + (t_max + open loop) 33 + 0.5 33^2 / (A_pr - g_m) with the paper gains:
    # 10 + 13 * 33 + 544.5 / 3.711 = 585.726 m
    assert pd.paper_separation_height_m(pd.load_gains()) == pytest.approx(585.726, abs=1e-3)


def test_main_writes_the_table_under_out_only(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "o"
    assert pd.main(["--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "tables").iterdir()) == [
        "paper-differences-flights.csv", "paper-differences-flights.md",
        "paper-differences.csv", "paper-differences.md"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # nothing beside --out
    data = json.loads((out / "data" / "paper-differences.json").read_text())
    assert data["figures"]["paper-withdrawal shipped"]["withdrawal_L"] == pytest.approx(
        OURS["withdrawal_L"], rel=OURS_REL["withdrawal_L"])
    assert math.isclose(data["paper"]["withdrawal_L"], PAPER["withdrawal_L"])
    assert list(data)[0] == "quick" and data["quick"] is False  # docs/design.md, Studies
    assert "| paper-withdrawal: distance from the separation point |" in capsys.readouterr().out
    assert pd.DEFAULT_OUT.as_posix() == "marsbrake-results"
