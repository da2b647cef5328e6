"""Small catalogues and curves for the yield-engine tests (built in memory, fast)."""
import numpy as np

from yieldao.defaults import YieldParams
from yieldao.yields.catalog import StarCatalog
from yieldao.yields.completeness import CompletenessCurves, time_grid_s


def small_catalog(distance_pc=(5.0, 8.0, 10.0, 14.0), v_mag=None, lbol=None, teff=None):
    d = np.asarray(distance_pc, dtype=float)
    n = d.size
    lbol = np.ones(n) if lbol is None else np.asarray(lbol, dtype=float)
    teff = np.full(n, 5778.0) if teff is None else np.asarray(teff, dtype=float)
    if v_mag is None:  # solar twins: V = 4.83 + 5 log10(d / 10)
        v_mag = 4.83 + 5 * np.log10(d / 10.0)
    nan = np.full(n, np.nan)
    return StarCatalog(name=np.array([f"star{i}" for i in range(n)], dtype=object),
                       distance_pc=d, v_mag=np.asarray(v_mag, dtype=float), lbol_lsun=lbol,
                       teff_k=teff, b_v_mag=nan, radius_rsun=np.ones(n),
                       angular_diameter_mas=nan, mass_msun=np.ones(n), ra_deg=nan,
                       dec_deg=nan, binary_sep_arcsec=nan,
                       hip_name=np.full(n, "", dtype=object),
                       spectral_type=np.full(n, "G2V", dtype=object))


def smooth_curves(n_stars=30, points=400, seed=1, p=YieldParams()):
    """C_s(t) = Cmax (1 - exp(-t / tau)) on a fine grid; AYO-like costs with overheads."""
    rng = np.random.default_rng(seed)
    p = YieldParams(time_grid_points=points, **{k: getattr(p, k) for k in (
        "min_visits", "overhead_fixed_s", "overhead_multiplier", "eta_earth")})
    tg = time_grid_s(p)
    cmax = rng.uniform(0.2, 0.9, n_stars)
    tau = 10 ** rng.uniform(3.5, 5.5, n_stars)
    compl = cmax[:, None] * (1 - np.exp(-tg[None, :] / tau[:, None]))
    cost = p.min_visits * (p.overhead_multiplier * tg + p.overhead_fixed_s)
    cost = np.broadcast_to(cost, compl.shape).copy()
    zeros = np.zeros_like(compl)
    return CompletenessCurves(time_grid_s=tg, completeness=compl, geometric_completeness=cmax,
                              char_time_s=zeros, cost_s=cost,
                              expected_eecs=p.eta_earth * compl, n_visits=p.min_visits,
                              eta_earth=p.eta_earth, floor_fraction=0.0, label="smooth")


def assert_times_match(got, ref, cr_planet, cr_floor, snr, rtol=1e-10):
    """Exposure times of two evaluations of the one ETC whose raw contrasts C differ in the
    last bits (the compiled kernels' libm ``exp`` against numpy's): the same planets are
    infinite, and the finite times agree to ``rtol`` times the ETC's amplification of an
    error in C.

    ``t = S^2 (cp + 2 cb) / (cp^2 - S^2 cf^2)`` with ``cb = b0 + leak C`` and ``cf ~ C``:
    ``|d ln t / d ln C| <= 1 + 2 S^2 cf^2 / (cp^2 - S^2 cf^2)``, which grows without bound
    as a planet nears the noise floor (the subtraction cancels), so a fixed relative
    tolerance holds only by the luck of the draw (1.7e-14 measured for a 1e-12 one).
    ``rtol`` is the house floor for different arithmetic (1e-10; a few ulp are needed).
    """
    got, ref = np.asarray(got), np.asarray(ref)
    np.testing.assert_array_equal(np.isinf(got), np.isinf(ref))
    fin = np.isfinite(ref)
    s2cf2 = snr ** 2 * np.asarray(cr_floor, dtype=float)[fin] ** 2
    amplification = 1.0 + 2.0 * s2cf2 / (np.asarray(cr_planet, dtype=float)[fin] ** 2 - s2cf2)
    err = np.abs(got[fin] / ref[fin] - 1.0) / amplification
    assert err.max(initial=0.0) <= rtol, (err.max(), amplification[np.argmax(err)])
