"""Isotropic-sample PCA fractions (section 4.4, random segments)."""
import numpy as np
import pytest

from yieldao.errors import InputError


def test_isotropic_mode_fractions_closed_forms_and_implied_count():
    """Many samples -> the population's equal shares (10/120, 40/120); fewer samples than
    modes -> rank n - 1 holds everything; the implied count inverts the curve."""
    from yieldao.wavefront.pca import implied_sample_count, isotropic_mode_fractions
    w = np.full(120, 90.0)
    f = isotropic_mode_fractions([200_000, 11, 300], w, (10, 40), draws=1, seed=1)
    # Marchenko-Pastur: the spread ~ 2 sqrt(120 / n) = 5 % at n = 2e5
    np.testing.assert_allclose(f[0], [10 / 120, 40 / 120], rtol=0.06)
    # rank 10 after centring: the 11th eigenvalue is LAPACK's rounding (~eps^2 of the
    # top one) and cumsum / sum add in other orders (an ulp); house floor 1e-10
    np.testing.assert_allclose(f[1], [1.0, 1.0], rtol=1e-10)
    assert f[2, 0] > f[0, 0] and f[2, 1] > f[0, 1]
    sizes = [100, 300, 1000, 3000]
    curve = isotropic_mode_fractions(sizes, w, (10,), draws=3)[:, 0]
    assert implied_sample_count(curve[1], sizes, curve) == pytest.approx(300, rel=1e-9)
    assert np.isnan(implied_sample_count(0.99, sizes, curve))
    with pytest.raises(InputError, match="weights"):
        isotropic_mode_fractions([100], np.ones(5), (10, 40))
