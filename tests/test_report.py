"""The report's decisions on hand-made numbers: the ablation rule (a mechanism sets the width) and
the flags on damage profiles the width tables would hide."""

import pytest

from warpsph.studies.report_ablation import ABLATION_CHANGE, peak_flag, peaks_cell, sets_width, width_change


def test_width_change_is_the_mean_relative_change_over_n():
    # |12/10 - 1| = 0.2, |9/10 - 1| = 0.1, |10/10 - 1| = 0: mean 0.1
    assert width_change([12.0, 9.0, 10.0], [10.0, 10.0, 10.0]) == pytest.approx(0.1, rel=1e-12)  # exact in float64


def test_a_mechanism_sets_the_width_by_its_change_or_by_its_spread():
    default = [10.0, 10.0, 10.0]
    # 25% wider at every N, still mesh independent: set by the change
    assert sets_width([12.5, 12.5, 12.5], default, control_spread=0.3)
    # 10% wider: under the 20% bound, and no spread: not set
    assert not sets_width([11.0, 11.0, 11.0], default, control_spread=0.3)
    # mean change 0.1 only, but widths 9, 10, 11 spread by 10% = the control's 10%: set by the spread
    assert sets_width([9.0, 10.0, 11.0], default, control_spread=0.1)
    assert not sets_width([9.0, 10.0, 11.0], default, control_spread=0.11)
    # the change bound is strict: exactly 20% does not exceed it
    assert not sets_width([10.0 * (1 + ABLATION_CHANGE)] * 3, default, control_spread=1.0)


def test_no_verdict_where_a_bar_has_no_zone():
    default = [10.0, 10.0, 10.0]
    assert sets_width([0.0, 9.0, 10.0], default, control_spread=0.3) is None  # N = 101 never damaged
    assert sets_width([float("nan"), 9.0, 10.0], default, control_spread=0.3) is None  # never reached 0.28
    assert sets_width([11.0, 11.0, 11.0], default, control_spread=float("nan")) is None  # no control to compare with


def test_profiles_with_several_peaks_or_an_off_centre_peak_are_flagged():
    spacing = 1.0e-3
    assert not peak_flag(1, 0.0, spacing)
    assert not peak_flag(1, -1.0e-3, spacing)  # one spacing off: still on the centre's station pair
    assert peak_flag(1, 3.0e-3, spacing)  # the h = 1.25 mm case's kind: 3 mm off a symmetric problem's centre
    assert peak_flag(2, 0.0, spacing)
    assert peak_flag(0, None, spacing)  # no peak where damage was expected
    assert peaks_cell(1, -2e-5, spacing) == "1 at +0.0"  # no '-0.0'
    assert peaks_cell(2, 3e-3, spacing) == "2 at +3.0 **(flag)**"
    assert peaks_cell(None, None, spacing) == "never"  # the moment (D_centre = 0.28) never came
