"""benchmarks/high_i_bins.py --effects: the bins centred on I_dry = 0.3, 1, 2 hold exactly the slices of that
quarter decade, and a factor run identical to the reference has no effect."""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
RUN = ROOT / "docs" / "validation" / "sensitivity_restitution_10d" / "r2d6s2_10d_e0.5"


def _module():
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))    # its sibling report_outputs
    spec = importlib.util.spec_from_file_location("high_i_bins", ROOT / "benchmarks" / "high_i_bins.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def high_i():
    if not (RUN / "profiles.nc").is_file():
        pytest.fail(f"{RUN} is committed and must be there")
    return _module()


def test_centred_bins_hold_the_slices_of_their_quarter_decade(high_i):
    from bedload.rheology.analysis import analyze_run

    ds = analyze_run(RUN)
    x, mu, phi = (ds[k].values.astype(float) for k in ("I_dry", "mu", "phi"))
    ok = np.isfinite(x) & (x > 0) & np.isfinite(mu) & np.isfinite(phi) & (phi >= high_i.MIN_PHI)
    bins = high_i.centred_bins(RUN)
    assert set(bins) == set(high_i.EFFECT_AT)
    for centre, (mean, stderr, n) in bins.items():
        inside = ok & (x >= centre * 10 ** -0.125) & (x < centre * 10 ** 0.125)
        assert n == int(inside.sum()) > 0
        assert mean == pytest.approx(float(mu[inside].mean()), rel=1e-12)
        assert math.isfinite(stderr) and stderr > 0


def test_a_factor_equal_to_the_reference_has_no_effect(high_i):
    result = high_i.effects([RUN], {"same": RUN})
    for row in result["rows"]:
        assert row["factors"]["same"]["effect"] == 0.0
        assert row["effect_error"] > 0       # one replica: the block error, times sqrt(2)
