"""Dynamic (cumulative) completeness: the Monte Carlo planets followed on their orbits
from visit to visit, AYO-style (Stark et al. 2015, ApJ 808, 149, sec. 2-3).

A planet counts at its first detection; each star's number of visits, the delay between
them and the exposure of a visit are chosen by the yield optimiser among the options this
module tabulates (:func:`dynamic_completeness_curves`). The photometry is that of
:mod:`yieldao.yields.completeness` (the same count-rate terms, exposure-time calculator
and contrast profiles), evaluated at each visit's orbital position in one compiled pass
over the planets, so nothing per (planet, visit) is stored: the population holds five
orbit elements per planet (:class:`OrbitPhotometry`).
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._jit import array, compiled, scalar
from ..contrast.products import ContrastMap
from ..defaults import ARCSEC_PER_RAD, AU_M, EARTH_RADIUS_M, PARSEC_M, YieldParams
from ..errors import InputError, check_in_range
from .catalog import StarCatalog
from .completeness import (CompletenessCurves, ContrastProfiles, MapPhotometry, _check_map,
                           field_of_view_arcsec, time_grid_s)
from .photometry import (Band, characterisation_band, count_rate_terms, detection_band,
                         exozodi_factor, exposure_time_one, photon_color_factor,
                         star_photon_flux, validate_params)
from .population import (EECPopulation, draw_eec_population, lambert_of_cos_one,
                         orbit_projection_one)

__all__ = ["OrbitPhotometry", "orbit_photometry", "orbit_times_s", "revisit_histograms",
           "dynamic_completeness_curves", "revisit_delays_yr"]

#: Columns of the per-star count-rate coefficients (:func:`_star_coefficients`).
_COEF = ("planet", "leak", "zodi", "exozodi", "detector", "floor")


@dataclass(frozen=True)
class _BandCoefficients:
    """One band's count rates per star, factorised into the separation-dependent
    coronagraph terms: at a planet of flux ratio eps, raw contrast C, core throughput T,
    core area Omega and sky throughput T_sky (exozodi at orbital distance r [AU])::

        CR_p  = planet eps T,   CR_b = leak C Omega + (zodi + exozodi / r^2) Omega T_sky
                                       + detector Omega,   CR_nf = floor f C T

    ``coef[s]`` holds (planet, leak, zodi, exozodi, detector, floor) of star s: the terms
    of :func:`~yieldao.yields.photometry.count_rate_terms` at eps = C = T = Omega = T_sky
    = f = 1 and r = 1 AU, each a product of these factors, so the factorisation is exact
    (up to rounding; the tests compare it with the array photometry).
    ``scalars`` = (lambda/D [arcsec], IWA [lambda/D], OWA [lambda/D], S/N)."""

    coef: np.ndarray        # (n_stars, 6)
    scalars: np.ndarray     # (4,)


@dataclass(frozen=True)
class OrbitPhotometry:
    """Contrast-independent photometry of every kept planet, on its whole orbit.

    Planets are grouped by star: those of star s are ``star_start[s]:star_start[s + 1]``.
    Per planet: orbit radius on the sky [arcsec], cos i, phase theta_0 at the first visit
    [rad], period [yr], full-phase flux ratio A_g (R / a)^2 and 1 / a^2 [AU^-2]. The
    coronagraph tables (``tables``: core throughput, core area, sky throughput on
    ``separation_lod``) are the map's.
    """

    n_stars: int
    n_per_star: int
    star_start: np.ndarray
    orbit_arcsec: np.ndarray
    cos_inclination: np.ndarray
    phase0_rad: np.ndarray
    period_yr: np.ndarray
    full_phase_flux_ratio: np.ndarray
    inv_orbit_au2: np.ndarray
    detection: _BandCoefficients
    characterisation: _BandCoefficients
    separation_lod: np.ndarray
    tables: np.ndarray              # (3, n_sep)
    map_wavelength_m: float
    map_photometry: MapPhotometry | None = None
    #: :func:`_grid_buckets` of ``separation_lod`` (set by :func:`orbit_photometry`).
    grid_bucket: np.ndarray | None = None
    grid_bucket_scale: float = 0.0

    def __len__(self) -> int:
        return int(self.orbit_arcsec.size)

    @property
    def star_index(self) -> np.ndarray:
        """Star of each planet."""
        return np.repeat(np.arange(self.n_stars), np.diff(self.star_start))

    def take(self, keep: np.ndarray) -> "OrbitPhotometry":
        """The photometry of the planets ``keep`` (boolean mask)."""
        keep = np.asarray(keep, dtype=bool)
        counts = np.bincount(self.star_index[keep], minlength=self.n_stars)
        start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        per = {n: getattr(self, n)[keep] for n in (
            "orbit_arcsec", "cos_inclination", "phase0_rad", "period_yr",
            "full_phase_flux_ratio", "inv_orbit_au2")}
        return replace(self, star_start=start, **per)


def _grid_buckets(grid: np.ndarray, per_node: int = 8):
    """A lookup that finds the interpolation node of a separation in O(1): bucket b of
    ``per_node`` x n equal buckets over [grid[0], grid[-1]] holds the node before the
    first node >= its lower edge, so the kernel's linear step from it ends at the node
    ``searchsorted(grid, x, "left")`` gives (tested against it)."""
    g = np.asarray(grid, dtype=float)
    nb = per_node * g.size
    scale = nb / (g[-1] - g[0])
    edges = g[0] + np.arange(nb) / scale
    start = np.maximum(np.searchsorted(g, edges, side="left") - 1, 0)
    return start.astype(np.int64), float(scale)


def _star_coefficients(band: Band, catalog: StarCatalog, mp: MapPhotometry,
                       p: YieldParams) -> _BandCoefficients:
    star_flux = star_photon_flux(catalog.v_mag, catalog.teff_k, band.wavelength_m, p)
    ez_1au = exozodi_factor(catalog.abs_v_mag, 1.0,
                            photon_color_factor(band.wavelength_m, catalog.teff_k), p)
    one = np.ones(len(catalog))
    r = count_rate_terms(star_flux=star_flux, flux_ratio=one, raw_contrast=one,
                         core_throughput=one, core_area_lod2=one, sky_throughput=one,
                         peak_per_lod2=mp.peak_per_lod2,
                         collecting_area_m2=mp.collecting_area_m2, exozodi_factor=ez_1au,
                         zodi_color=float(photon_color_factor(band.wavelength_m,
                                                              p.sun_teff_k)),
                         floor_fraction=1.0, band=band, p=p)
    coef = np.stack([np.broadcast_to(np.asarray(x, dtype=float), one.shape)
                     for x in (r.planet, r.leak, r.zodi, r.exozodi, r.detector,
                               r.noise_floor)], axis=1)
    scal = np.array([band.lod_arcsec(p.telescope_diameter_m), band.iwa_lod, band.owa_lod,
                     band.snr])
    return _BandCoefficients(coef=np.ascontiguousarray(coef), scalars=scal)


def orbit_photometry(catalog: StarCatalog, cmap: ContrastMap, p: YieldParams = YieldParams(),
                     population: EECPopulation | None = None) -> OrbitPhotometry:
    """Draw (or take) the EECs on whole orbits and precompute their photometry.

    ``population`` must be drawn with ``whole_orbits=True`` (one entry per planet, at
    the phase of its first visit); by default it is drawn from ``p``.
    """
    validate_params(p)
    mp = _check_map(cmap, p)
    if population is None:
        population = draw_eec_population(catalog, p, field_arcsec=field_of_view_arcsec(p),
                                         n_epochs=1, whole_orbits=True)
    if not population.whole_orbits or population.n_epochs != 1:
        raise InputError("dynamic completeness needs a population drawn on whole orbits "
                         "(draw_eec_population(..., whole_orbits=True), one epoch)")
    if population.n_stars != len(catalog):
        raise InputError(f"population has {population.n_stars} stars, catalogue "
                         f"{len(catalog)}")
    s = population.star_index
    if np.any(np.diff(s) < 0):
        raise InputError("population entries must be grouped by star")
    counts = np.bincount(s, minlength=len(catalog))
    a = population.semi_major_axis_au
    tables = np.stack([cmap.core_throughput, cmap.core_area_lod2, cmap.sky_throughput])
    bucket, scale = _grid_buckets(cmap.separation_lod)
    return OrbitPhotometry(
        n_stars=len(catalog), n_per_star=population.n_per_star,
        star_start=np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
        orbit_arcsec=(a * AU_M / (catalog.distance_pc[s] * PARSEC_M) * ARCSEC_PER_RAD),
        cos_inclination=population.cos_inclination, phase0_rad=population.orbit_phase_rad,
        period_yr=population.period_yr,
        full_phase_flux_ratio=p.geometric_albedo * (population.radius_rearth * EARTH_RADIUS_M
                                                    / (a * AU_M)) ** 2,
        inv_orbit_au2=1.0 / a ** 2,
        detection=_star_coefficients(detection_band(p, mp.bandwidth_fraction), catalog,
                                     mp, p),
        characterisation=_star_coefficients(characterisation_band(p), catalog, mp, p),
        separation_lod=np.ascontiguousarray(cmap.separation_lod, dtype=float),
        tables=np.ascontiguousarray(tables, dtype=float),
        map_wavelength_m=cmap.wavelength_m, map_photometry=mp,
        grid_bucket=bucket, grid_bucket_scale=scale)


@compiled
def _fill_times(m0, m1, cos_step, sin_step, cos0, sin0, s, i, orbit_arcsec, cos_i, eps_full,
                inv_a2, coef, scal, grid, bucket, bucket_scale, tables, logc, row,
                floor_fraction, flags, out):
    """``out[m]``, m in [m0, m1): exposure time [s] of planet i (of star s) in one band
    at the phase theta_0 + 2 pi m / M (cos and sin of theta_0 rotated by ``cos_step[m]``,
    ``sin_step[m]``); inf outside the band's IWA-OWA or below the floor.

    The geometry of :func:`~yieldao.yields.population.orbit_projection_one`, the map's
    terms interpolated linearly at the separation (log C linearly in log; the node from
    :func:`_grid_buckets`), the rates of :class:`_BandCoefficients`, the time of
    :func:`~yieldao.yields.photometry.exposure_time_one`. ``flags`` = (exozodi at the
    projected separation instead of the orbit radius, noise floor on the stellar leakage
    instead of the planet core) as 0/1 (``YieldParams.exozodi_distance``,
    ``noise_floor_reference``). One call per planet (a call per phase measured 2x
    slower: the planet's terms are then reloaded for every phase)."""
    orbit_lod = orbit_arcsec[i] / scal[0]
    ci = cos_i[i]
    n = grid.size
    planet = coef[s, 0] * eps_full[i]
    sky = coef[s, 2] + coef[s, 3] * inv_a2[i]
    ez_projected = flags[0] != 0
    floor_on_leak = flags[1] != 0
    for m in range(m0, m1):
        proj, cos_beta = orbit_projection_one(cos0 * cos_step[m] - sin0 * sin_step[m],
                                              sin0 * cos_step[m] + cos0 * sin_step[m], ci)
        x = orbit_lod * proj
        if x < scal[1] or x > scal[2]:
            out[m] = np.inf
            continue
        x = min(max(x, grid[0]), grid[n - 1])
        # the first node >= x ("searchsorted left") from the bucket table, then a step
        lo = bucket[min(int((x - grid[0]) * bucket_scale), bucket.size - 1)]
        while grid[lo] < x:
            lo += 1
        i1 = min(max(lo, 1), n - 1)
        i0 = i1 - 1
        w = (x - grid[i0]) / (grid[i1] - grid[i0])
        tc = (1 - w) * tables[0, i0] + w * tables[0, i1]
        om = (1 - w) * tables[1, i0] + w * tables[1, i1]
        ts = (1 - w) * tables[2, i0] + w * tables[2, i1]
        c = np.exp((1 - w) * logc[row, i0] + w * logc[row, i1])
        cr_p = planet * lambert_of_cos_one(cos_beta) * tc
        if ez_projected:    # exozodi ~ 1 / (projected separation)^2
            sky = coef[s, 2] + coef[s, 3] * inv_a2[i] / (proj * proj)
        cr_b = coef[s, 1] * c * om + sky * om * ts + coef[s, 4] * om
        cr_nf = coef[s, 5] * floor_fraction * c * (om if floor_on_leak else tc)
        out[m] = exposure_time_one(cr_p, cr_b, cr_nf, scal[3])


@compiled
def _grid_bin(t, tg, log_t0, inv_dlog):
    """The first index b with ``tg[b] >= t`` (``searchsorted`` "left"; ``tg.size`` when
    none): a guess from the log-spaced grid, corrected exactly for any increasing one."""
    k = tg.size
    if not t <= tg[k - 1]:
        return k
    if t <= tg[0]:
        return 0
    b = min(max(int(np.ceil((np.log(t) - log_t0) * inv_dlog)), 1), k - 1)
    while b > 0 and tg[b - 1] >= t:
        b -= 1
    while tg[b] < t:
        b += 1
    return b


_F1 = array(np.float64, 1)
_F2 = array(np.float64, 2)


@compiled(signature=(array(np.int64, 1), *[_F1] * 5, _F2, _F1, _F1, array(np.int64, 1),
                     scalar(np.float64), _F2, _F2, array(np.int64, 1), scalar(np.float64),
                     scalar(np.int64), array(np.int64, 1), _F2))
def _phase_times_kernel(star_start, orbit_arcsec, cos_i, phase0, eps_full, inv_a2, coef,
                        scal, grid, bucket, bucket_scale, tables, logc, prof, floor_fraction,
                        m_phase, flags, out):
    """``out[i, m]``: exposure time of planet i at phase theta_0 + 2 pi m / m_phase; with
    one column, ``out[i, 0]`` is the shortest of the ``m_phase`` times."""
    one = out.shape[1] == 1
    cos_step = np.cos(2 * np.pi * np.arange(m_phase) / m_phase)
    sin_step = np.sin(2 * np.pi * np.arange(m_phase) / m_phase)
    buf = np.empty(m_phase)
    for s in range(star_start.size - 1):
        for i in range(star_start[s], star_start[s + 1]):
            _fill_times(0, m_phase, cos_step, sin_step, np.cos(phase0[i]), np.sin(phase0[i]),
                        s, i, orbit_arcsec, cos_i, eps_full, inv_a2, coef, scal, grid,
                        bucket, bucket_scale, tables, logc, prof[s], floor_fraction, flags,
                        buf)
            if one:
                out[i, 0] = buf.min()
            else:
                out[i, :] = buf


def _flags(p: YieldParams) -> np.ndarray:
    """The kernels' convention flags (:func:`_fill_times`, :func:`_revisit_kernel`)."""
    return np.array([p.exozodi_distance == "projected",
                     p.noise_floor_reference == "stellar-leakage",
                     p.count_rule == "characterisable"], dtype=np.int64)


def orbit_times_s(phot: OrbitPhotometry, contrast: ContrastProfiles, floor_fraction: float,
                  n_phases: int, band: str = "detection", shortest: bool = False,
                  p: YieldParams = YieldParams()) -> np.ndarray:
    """Exposure times [s] of every planet at ``n_phases`` equally spaced phases of its
    orbit, the first at its first visit: (n_planets, n_phases); with ``shortest``, only
    the shortest of them, (n_planets,). ``band``: "detection" or "characterisation";
    ``p`` gives the conventions (``exozodi_distance``, ``noise_floor_reference``), which
    must be those ``phot`` was computed with."""
    check_in_range("floor_fraction", floor_fraction, 0.0, None)
    if band not in ("detection", "characterisation"):
        raise InputError(f"band = {band!r} must be 'detection' or 'characterisation'")
    bc = phot.detection if band == "detection" else phot.characterisation
    logc = contrast.log_detection if band == "detection" else contrast.log_characterisation
    out = np.empty((len(phot), 1 if shortest else int(n_phases)))
    _phase_times_kernel(phot.star_start, phot.orbit_arcsec, phot.cos_inclination,
                        phot.phase0_rad, phot.full_phase_flux_ratio, phot.inv_orbit_au2,
                        bc.coef, bc.scalars, phot.separation_lod, phot.grid_bucket,
                        phot.grid_bucket_scale, phot.tables,
                        np.ascontiguousarray(logc, dtype=float),
                        np.ascontiguousarray(contrast.profile_of_star, dtype=np.int64),
                        float(floor_fraction), int(n_phases), _flags(p), out)
    return out[:, 0] if shortest else out


@compiled(signature=(array(np.int64, 1), *[_F1] * 6, _F2, _F1, _F2, _F1, _F1,
                     array(np.int64, 1), scalar(np.float64), _F2, _F2, _F2,
                     array(np.int64, 1), scalar(np.float64), scalar(np.int64), _F1, _F1,
                     scalar(np.int64), _F1, _F1, array(np.int64, 1), array(np.float64, 4),
                     array(np.float64, 4)))
def _revisit_kernel(star_start, orbit_arcsec, cos_i, phase0, period, eps_full, inv_a2,
                    coef_d, scal_d, coef_c, scal_c, grid, bucket, bucket_scale, tables,
                    logc_d, logc_c, prof,
                    floor_fraction, m_phase, delays, ratios, max_visits, tg, charge_rule,
                    flags, counts, chdiff):
    """Per star s, delay d, revisit exposure ratio q, visit j and exposure bin b
    (:func:`dynamic_completeness_curves`), with the first two on one axis, d x n_q + q:

    * ``counts[s, d n_q + q, j, b]``: the number of planets detected within visits 0..j
      when the first visit's exposure is ``tg[b]`` and every later one ``ratios[q] tg[b]``
      (a revisit detects if t_det <= ratios[q] tg[b], i.e. t_det / ratios[q] <= tg[b]) --
      accumulated as +1 at the bin of a planet's running-minimum
      detection time where it drops at visit j and -1 at the bin it left (bin K: not
      detected within the grid), then summed over j and over b;
    * ``chdiff[s, d n_q + q, j, b]``: the characterisation charge of the planets first detected
      within visits 0..j at exposure ``tg[b]`` -- accumulated as the charge of visit j, +
      at its bin and - at the bin it left (visit j is the first detection for exposures in
      between), then summed in the same way.

    The detection times are tabulated once per planet at ``m_phase`` equally spaced phases
    and visit j reads the sample nearest to theta_0 + 2 pi j d / P; characterisation is
    evaluated at the first-detection visits only (at every phase when ``flags[2]``, the
    "characterisable" count rule: a phase whose characterisation is impossible detects
    nothing). ``charge_rule`` = (overhead multiplier, fixed overhead [s], longest
    characterisation [s]); ``flags`` as :func:`_fill_times`'s, then the count rule.
    """
    k = tg.size
    t_det = np.empty(m_phase)
    t_char = np.empty(m_phase)
    charge = np.empty(m_phase)
    bins = np.empty(m_phase, dtype=np.int64)
    nq = ratios.size
    bins_rev = np.empty((nq, m_phase), dtype=np.int64)
    count_characterisable = flags[2] != 0
    log_t0 = np.log(tg[0])
    inv_dlog = (k - 1) / np.log(tg[k - 1] / tg[0])
    cos_step = np.cos(2 * np.pi * np.arange(m_phase) / m_phase)
    sin_step = np.sin(2 * np.pi * np.arange(m_phase) / m_phase)
    inv_m = 1.0 / m_phase
    floor_on_leak = flags[1] != 0
    for s in range(star_start.size - 1):
        r = prof[s]
        # a planet is detectable at some phase only if its full-phase flux ratio beats the
        # floor at the profile's lowest contrast (Phi <= 1; log-linear interpolation never
        # goes below the nodes): CR_p > S/N CR_nf <=> eps Phi > S/N f C floor / planet
        c_min = np.exp(logc_d[r].min())
        eps_min = 0.999999 * scal_d[3] * floor_fraction * c_min * coef_d[s, 5] / coef_d[s, 0]
        for i in range(star_start[s], star_start[s + 1]):
            if not floor_on_leak and eps_full[i] <= eps_min:
                continue                          # below the floor at every phase
            c0, s0 = np.cos(phase0[i]), np.sin(phase0[i])
            _fill_times(0, m_phase, cos_step, sin_step, c0, s0, s, i, orbit_arcsec, cos_i,
                        eps_full, inv_a2, coef_d, scal_d, grid, bucket, bucket_scale, tables,
                        logc_d, r, floor_fraction, flags, t_det)
            if not t_det.min() <= tg[k - 1]:      # never detected within the grid
                continue
            charge[:] = -1.0                      # not evaluated yet
            if count_characterisable:             # a phase counts only if it can be
                _fill_times(0, m_phase, cos_step, sin_step, c0, s0, s, i, orbit_arcsec,
                            cos_i, eps_full, inv_a2, coef_c, scal_c, grid, bucket,
                            bucket_scale, tables, logc_c, r, floor_fraction, flags, t_char)
                for m in range(m_phase):          # followed up at 950 nm
                    charge[m] = (charge_rule[0] * t_char[m] + charge_rule[1]
                                 if t_char[m] <= charge_rule[2] else 0.0)
                    if charge[m] == 0.0:
                        t_det[m] = np.inf
            for m in range(m_phase):              # the time-grid bin of each phase sample
                bins[m] = _grid_bin(t_det[m], tg, log_t0, inv_dlog)
                for q in range(nq):               # ... seen by a revisit of ratio q
                    bins_rev[q, m] = (bins[m] if ratios[q] == 1.0 else
                                      _grid_bin(t_det[m] / ratios[q], tg, log_t0, inv_dlog))
            for dq in range(delays.size * nq):
                d = dq // nq
                q = dq - d * nq
                prev = k
                step = delays[d] / period[i] * m_phase     # phase samples per delay
                for j in range(max_visits):
                    pos = j * step + 0.5                   # the nearest sample, mod M
                    m = int(pos - m_phase * np.floor(pos * inv_m))
                    if m >= m_phase:
                        m -= m_phase
                    elif m < 0:
                        m += m_phase
                    lo = bins[m] if j == 0 else bins_rev[q, m]
                    if lo >= prev:        # the running minimum drops: a first detection
                        continue
                    if charge[m] < 0:
                        _fill_times(m, m + 1, cos_step, sin_step, c0, s0, s, i, orbit_arcsec,
                                    cos_i, eps_full, inv_a2, coef_c, scal_c, grid, bucket,
                                    bucket_scale, tables, logc_c, r, floor_fraction, flags,
                                    t_char)
                        charge[m] = (charge_rule[0] * t_char[m] + charge_rule[1]
                                     if t_char[m] <= charge_rule[2] else 0.0)
                    ch = charge[m]
                    counts[s, dq, j, lo] += 1.0
                    counts[s, dq, j, prev] -= 1.0
                    chdiff[s, dq, j, lo] += ch
                    chdiff[s, dq, j, prev] -= ch
                    prev = lo
        # the star's histograms: summed over the visits, then over the exposure bins
        for d in range(delays.size * nq):
            for j in range(1, max_visits):
                for b in range(k + 1):
                    counts[s, d, j, b] += counts[s, d, j - 1, b]
                    chdiff[s, d, j, b] += chdiff[s, d, j - 1, b]
            for j in range(max_visits):
                for b in range(1, k + 1):
                    counts[s, d, j, b] += counts[s, d, j, b - 1]
                    chdiff[s, d, j, b] += chdiff[s, d, j, b - 1]


#: Compiled kernels of this module (for :func:`yieldao._jit.precompile`).
KERNELS = (_phase_times_kernel, _revisit_kernel)


def revisit_delays_yr(p: YieldParams) -> np.ndarray:
    """The delays between visits the dynamic completeness chooses from [yr]: those of
    ``p.revisit_delays_yr`` that fit ``min_visits`` visits in ``survey_span_yr``."""
    d = np.asarray(p.revisit_delays_yr, dtype=float)
    return d[(p.min_visits - 1) * d <= p.survey_span_yr]


def revisit_histograms(phot: OrbitPhotometry, contrast: ContrastProfiles,
                       floor_fraction: float, p: YieldParams, delays: np.ndarray,
                       ratios=(1.0,)):
    """Per star s, delay ``delays[d]``, revisit exposure ratio ``ratios[q]``, visit j and
    first-visit exposure ``time_grid_s(p)[b]``: the number of planets detected within
    visits 0..j, ``counts[s, d, q, j, b]``, and the characterisation charge [s] of those
    planets at their first detection, ``charge[s, d, q, j, b]`` (unweighted by
    eta_earth), both (n_stars, n_delays, n_ratios, max_visits, K + 1); the last bin
    holds the undetected (:func:`_revisit_kernel`)."""
    tg = time_grid_s(p)
    ratios = np.ascontiguousarray(ratios, dtype=float)
    nd, nq = len(delays), ratios.size
    shape = (phot.n_stars, nd * nq, int(p.max_visits), tg.size + 1)
    counts, charge = np.zeros(shape), np.zeros(shape)
    _revisit_kernel(phot.star_start, phot.orbit_arcsec, phot.cos_inclination,
                    phot.phase0_rad, phot.period_yr, phot.full_phase_flux_ratio,
                    phot.inv_orbit_au2, phot.detection.coef, phot.detection.scalars,
                    phot.characterisation.coef, phot.characterisation.scalars,
                    phot.separation_lod, phot.grid_bucket, phot.grid_bucket_scale,
                    phot.tables, np.ascontiguousarray(contrast.log_detection, dtype=float),
                    np.ascontiguousarray(contrast.log_characterisation, dtype=float),
                    np.ascontiguousarray(contrast.profile_of_star, dtype=np.int64),
                    float(floor_fraction), int(p.orbit_phase_samples),
                    np.ascontiguousarray(delays, dtype=float), ratios, int(p.max_visits), tg,
                    np.array([p.overhead_multiplier, p.overhead_fixed_s,
                              p.max_single_observation_s]), _flags(p), counts, charge)
    full = (phot.n_stars, nd, nq, int(p.max_visits), tg.size + 1)
    return counts.reshape(full), charge.reshape(full)


def dynamic_completeness_curves(phot: OrbitPhotometry, contrast: ContrastProfiles,
                                floor_fraction: float, p: YieldParams = YieldParams(),
                                label: str = "") -> CompletenessCurves:
    """Cumulative ("dynamic") completeness over revisits, AYO-style (Stark et al. 2015).

    Each Monte Carlo planet moves on its circular orbit between visits; it counts at its
    first detection. For every star the curves hold one option per (number of visits n,
    exposure t of the first visit, ratio r of the later visits' exposure to t): n from
    ``min_visits`` (the paper's six) to ``max_visits``, t on
    :func:`~yieldao.yields.completeness.time_grid_s`, r in ``revisit_exposure_ratios``
    (default 1: equal exposures), each with the delay between visits (from
    :func:`revisit_delays_yr`, all n visits within ``survey_span_yr``) that detects the
    most planets. Costs: m t (1 + (n - 1) r) + n t_fixed plus the characterisation of every
    detected, characterisable EEC, charged at the epoch of its first detection (m t_char
    + t_fixed, times eta_earth). The options are sorted by cost, the order
    :func:`yieldao.yields.optimizer.allocate` expects.

    Parameters
    ----------
    phot : OrbitPhotometry
        Planets on whole orbits (:func:`orbit_photometry`).
    contrast : ContrastProfiles
    floor_fraction : float
    p : YieldParams

    Notes
    -----
    Where the model approximates AYO:

    * visit phases: visit k of a planet of period P is at phase theta_0 + 2 pi k delay / P,
      read at the nearest of ``orbit_phase_samples`` equally spaced phases of its orbit
      (24 by default: +-7.5 deg; the convergence in phase samples is measured by
      ``studies/yield_ladder.py``);
    * the visits of a star have the same exposure (AYO optimises each one); with
      ``revisit_exposure_ratios`` the revisits may take another exposure, ratio r of the
      first (the options then span r too: the cost of the equal-exposure approximation
      is measured by ``studies/yield_ladder.py``, rows beside the ladder). The delays are
      equal, and the delay is chosen per option from a fixed list;
    * the calendar only enters through ``survey_span_yr`` (all visits of a star within it);
      no scheduling conflicts (solar exclusion, slews between targets) are modelled.
    """
    if not isinstance(phot, OrbitPhotometry):
        raise InputError("dynamic completeness needs the photometry of planets on whole "
                         "orbits (orbit_photometry; prepare(..) with yields.survey_model = "
                         "'dynamic')")
    check_in_range("floor_fraction", floor_fraction, 0.0, None)
    if p.max_visits < p.min_visits:
        raise InputError(f"yields.max_visits = {p.max_visits} must be >= min_visits = "
                         f"{p.min_visits}")
    delays = revisit_delays_yr(p)
    if delays.size == 0:
        raise InputError(f"no delay of yields.revisit_delays_yr = {p.revisit_delays_yr} fits "
                         f"{p.min_visits} visits in survey_span_yr = {p.survey_span_yr}")
    ratios = np.asarray(p.revisit_exposure_ratios, dtype=float)
    tg = time_grid_s(p)
    k = tg.size
    n, npl = phot.n_stars, phot.n_per_star
    counts, chdiff = revisit_histograms(phot, contrast, floor_fraction, p, delays, ratios)
    # n visits: completeness from the histogram after visit n - 1, characterisation from
    # the first-detection intervals of visits 0..n-1
    nv = np.arange(p.min_visits, p.max_visits + 1)
    nv = nv[(nv - 1) * delays.min() <= p.survey_span_yr]    # some delay fits n visits
    compl_all = counts[:, :, :, nv - 1, :k] / npl               # (n, nd, nq, nv, k)
    char_all = p.eta_earth * chdiff[:, :, :, nv - 1, :k] / npl
    fits = (nv[None, :] - 1) * delays[:, None] <= p.survey_span_yr    # (nd, nv)
    masked = np.where(fits[None, :, None, :, None], compl_all, -1.0)
    # the delay that detects the most (the first, i.e. the shortest listed, on ties)
    best = np.argmax(masked, axis=1)                           # (n, nq, nv, k)
    best_c = np.take_along_axis(masked, best[:, None], axis=1)[:, 0]
    best_ch = np.take_along_axis(char_all, best[:, None], axis=1)[:, 0]
    best_d = delays[best]
    shape = best_c.shape
    exposure = np.broadcast_to(tg, shape)                      # of the first visit
    ratio = np.broadcast_to(ratios[None, :, None, None], shape)
    visits = np.broadcast_to(nv[None, None, :, None], shape)
    observing = exposure * (1 + (visits - 1) * ratio)          # all visits' exposures
    cost = p.overhead_multiplier * observing + visits * p.overhead_fixed_s + best_ch
    order = np.argsort(cost.reshape(n, -1), axis=1, kind="stable")

    def flat(a):
        return np.take_along_axis(np.asarray(a, dtype=float).reshape(n, -1), order, axis=1)

    compl = flat(best_c)
    return CompletenessCurves(time_grid_s=tg, completeness=compl,
                              geometric_completeness=compl.max(axis=1),
                              char_time_s=flat(best_ch), cost_s=flat(cost),
                              expected_eecs=p.eta_earth * compl, n_visits=int(p.min_visits),
                              eta_earth=float(p.eta_earth),
                              floor_fraction=float(floor_fraction),
                              label=label or contrast.label,
                              option_exposure_s=flat(exposure),
                              option_visits=flat(visits).astype(np.int64),
                              option_delay_yr=flat(best_d),
                              option_revisit_ratio=flat(ratio))
