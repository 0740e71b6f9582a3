"""photogeom.core.statistics against scipy.special (the reference the light install drops)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import special

from photogeom.core.statistics import MAX_DEGREES_OF_FREEDOM, chi2_sf, erfc, normal_two_sided_p
from photogeom.errors import InputError

X = np.concatenate([[0.0, 1e-300, 1e-12, 1e-3], np.logspace(-2, 3.2, 300)])


@pytest.mark.parametrize("dof", [*range(1, 41), 99, 100, 1000])
def test_chi2_sf_is_scipy_gammaincc(dof: int) -> None:
    ref = special.gammaincc(dof / 2.0, X / 2.0)
    got = chi2_sf(X, dof)
    big = ref > 1e-290  # below, both are denormal or 0
    np.testing.assert_allclose(got[big], ref[big], rtol=5e-13, atol=0)
    assert np.all(np.abs(got[~big]) < 1e-280)


def test_chi2_sf_edges() -> None:
    out = chi2_sf([-1.0, 0.0, np.inf, np.nan], 3)
    assert out[0] == 1.0 and out[1] == 1.0 and out[2] == 0.0 and np.isnan(out[3])
    assert chi2_sf(np.ones((2, 3)), 2).shape == (2, 3)


def test_erfc_and_the_normal_p_value_are_scipy() -> None:
    z = np.linspace(-30.0, 30.0, 1200).reshape(3, -1)
    # the C library's erfc and scipy's (Cephes) part by up to 6e-14 relative in the far tail
    np.testing.assert_allclose(erfc(z), special.erfc(z), rtol=1e-13, atol=1e-300)
    two_sided = special.erfc(np.abs(z) / np.sqrt(2))
    np.testing.assert_allclose(normal_two_sided_p(z), two_sided, rtol=1e-13, atol=1e-300)
    assert np.isnan(erfc(np.nan)) and erfc(np.inf) == 0.0


@pytest.mark.parametrize("dof", [0, -1, MAX_DEGREES_OF_FREEDOM + 1, 2.5, True])
def test_bad_degrees_of_freedom_are_refused(dof: object) -> None:
    with pytest.raises(InputError, match="dof: expected"):
        chi2_sf(1.0, dof)  # type: ignore[arg-type]
