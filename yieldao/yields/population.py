"""Exo-Earth candidate (EEC) population: Monte Carlo planets around each star.

EEC definition of the LUVOIR/HabEx reports as used by AYO (Stark et al. 2014, ApJ 795,
122; Stark et al. 2015, ApJ 808, 149; Stark et al. 2019, JATIS 5, 024009) and adopted by
the paper (section 4.3, ``subsec:yield_performance``): circular orbits with semi-major axis
a in [0.95, 1.67] AU x sqrt(L / L_sun), planet radius in [0.8 a_EE^-1/2, 1.4] R_earth
(a_EE = a / sqrt(L) the Earth-equivalent semi-major axis), geometric albedo 0.2 at all
wavelengths, Lambert phase function, isotropic orbit orientations.

Where the definitions are silent we choose (documented, parameters of the draw): a and R
are drawn log-uniformly (occurrence rates are densities per log a and log R, the SAG13
convention) and the orbital phase uniformly.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from .._jit import array, compiled
from ..defaults import ARCSEC_PER_RAD, AU_M, EARTH_RADIUS_M, PARSEC_M, YieldParams
from ..errors import InputError, check_integer
from .catalog import StarCatalog

__all__ = ["EECPopulation", "draw_eec_population", "lambert_phase", "planet_flux_ratio",
           "orbit_geometry"]


@compiled
def lambert_one(beta):
    """:func:`lambert_phase` of one phase angle (compiled; the formula's one home)."""
    return (np.sin(beta) + (np.pi - beta) * np.cos(beta)) / np.pi


@compiled(inline=True)
def lambert_of_cos_one(cos_beta):
    """:func:`lambert_one` from cos beta (sin beta = sqrt(1 - cos^2 beta), beta in [0, pi]):
    one inverse function instead of three (the revisit kernel's form; the tests check it
    against :func:`lambert_phase`)."""
    return (np.sqrt(max(0.0, 1.0 - cos_beta * cos_beta))
            + (np.pi - np.arccos(min(1.0, max(-1.0, cos_beta)))) * cos_beta) / np.pi


@compiled(inline=True)
def orbit_projection_one(cos_theta, sin_theta, cos_i):
    """Projected separation over orbit radius and cos of the phase angle of a planet at
    orbital phase theta (given by its cosine and sine) on a circular orbit of inclination
    cos i (the formulas' one home).

    The orbit is inclined by i about the sky's x axis and the observer looks along -z:
    the planet is at (cos theta, sin theta cos i, sin theta sin i) orbit radii, so its
    projected separation is sqrt(cos^2 theta + sin^2 theta cos^2 i) and cos beta =
    sin theta sin i (full phase behind the star)."""
    c, s = cos_theta, sin_theta
    return np.sqrt(c * c + s * s * cos_i * cos_i), s * np.sqrt(1.0 - cos_i * cos_i)


@compiled
def orbit_geometry_one(theta, cos_i):
    """Projected separation over orbit radius and phase angle [rad] at orbital phase
    ``theta`` (:func:`orbit_projection_one`)."""
    proj, cb = orbit_projection_one(np.cos(theta), np.sin(theta), cos_i)
    return proj, np.arccos(min(1.0, max(-1.0, cb)))


@compiled(signature=(array(np.float64, 1),) * 2)
def _lambert_loop(beta, out):
    for i in range(out.size):
        out[i] = lambert_one(beta[i])


@compiled(signature=(array(np.float64, 1),) * 4)
def _geometry_loop(theta, cos_i, proj, beta):
    for i in range(theta.size):
        proj[i], beta[i] = orbit_geometry_one(theta[i], cos_i[i])


#: Compiled kernels of this module (for :func:`yieldao._jit.precompile`).
KERNELS = (_lambert_loop, _geometry_loop)


def lambert_phase(phase_angle_rad) -> np.ndarray:
    """Lambert-sphere phase function Phi(beta) = [sin b + (pi - b) cos b] / pi.

    Phi(0) = 1 (full phase), Phi(pi/2) = 1/pi (quadrature), Phi(pi) = 0.
    """
    b = np.asarray(phase_angle_rad, dtype=float)
    out = np.empty(b.shape)
    _lambert_loop(np.ascontiguousarray(b).ravel(), out.reshape(-1))
    return out


def orbit_geometry(theta_rad, cos_inclination):
    """Projected separation in orbit radii and phase angle [rad] on circular orbits,
    vectorised (:func:`orbit_geometry_one`)."""
    th, ci = np.broadcast_arrays(np.asarray(theta_rad, dtype=float),
                                 np.asarray(cos_inclination, dtype=float))
    proj, beta = np.empty(th.shape), np.empty(th.shape)
    _geometry_loop(np.ascontiguousarray(th).ravel(), np.ascontiguousarray(ci).ravel(),
                   proj.reshape(-1), beta.reshape(-1))
    return proj, beta


def planet_flux_ratio(albedo, radius_m, orbital_distance_m, phase_angle_rad) -> np.ndarray:
    """Reflected-light planet-to-star flux ratio A_g Phi(beta) (R_p / r)^2 ([S14] eq. 2)."""
    return (np.asarray(albedo) * lambert_phase(phase_angle_rad)
            * (np.asarray(radius_m) / np.asarray(orbital_distance_m)) ** 2)


@dataclass(frozen=True)
class EECPopulation:
    """Monte Carlo EECs, ``n_per_star`` drawn around each star.

    Only the planets kept by the draw's field-of-view cut are stored (flattened, grouped
    by star, ``n_epochs`` consecutive entries per planet -- one per orbital phase);
    completeness fractions are always counted over ``n_per_star``. Separations
    are projected on the sky; flux ratios are wavelength independent (grey albedo).
    """

    n_per_star: int
    n_stars: int
    star_index: np.ndarray          # (n_kept,) int64, non-decreasing
    semi_major_axis_au: np.ndarray  # (n_kept,)
    radius_rearth: np.ndarray
    phase_angle_rad: np.ndarray
    separation_arcsec: np.ndarray
    flux_ratio: np.ndarray
    seed: int
    #: Epochs (visits) per planet; entries are planet-major, ``n_epochs`` per planet.
    n_epochs: int = 1
    #: Planets kept if their orbit crosses the field at some phase (dynamic completeness,
    #: :func:`draw_eec_population`'s ``whole_orbits``) instead of at the drawn epochs.
    whole_orbits: bool = False
    #: Orbital period [yr] (Kepler's third law, circular orbit), cos of the inclination
    #: and orbital phase theta [rad] of each entry: the orbit elements that propagate it.
    period_yr: np.ndarray | None = None
    cos_inclination: np.ndarray | None = None
    orbit_phase_rad: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.star_index.size)

    def take(self, keep: np.ndarray) -> "EECPopulation":
        """The population of the entries ``keep`` (boolean mask over the entries; keep
        every epoch of a planet or none, as the entries are planet-major)."""
        return replace(self, **{f.name: getattr(self, f.name)[keep] for f in fields(self)
                                if isinstance(getattr(self, f.name), np.ndarray)})


_CHUNK_STARS = 128  # fixed, so that a seed always gives the same planets


def draw_eec_population(catalog: StarCatalog, params: YieldParams = YieldParams(),
                        n_per_star: int | None = None, seed: int | None = None,
                        field_arcsec=(0.0, np.inf), n_epochs: int | None = None,
                        whole_orbits: bool = False) -> EECPopulation:
    """Draw EECs around every star of ``catalog`` with a seeded generator.

    Parameters
    ----------
    catalog : StarCatalog
    params : YieldParams
        ``hz_inner_au``, ``hz_outer_au``, ``radius_min_coeff_rearth``,
        ``radius_max_rearth``, ``geometric_albedo``; ``n_planets_per_star`` and ``seed``
        unless given here.
    n_per_star : int, optional
    seed : int, optional
    field_arcsec : (float, float)
        Keep only planets whose projected separation lies in [inner, outer] arcsec
        (the detection IWA-OWA): the others can never be detected, so storing them
        would only cost memory. Completeness stays normalised by ``n_per_star``.
    n_epochs : int, optional
        Orbital phases drawn per planet (``detection_epochs`` by default): 1 gives
        single-visit completeness; with more, a planet is kept if it is in the field at
        any epoch and counts as detected if any epoch detects it (AYO's revisits,
        [S15]; phases independent and uniform, a choice).
    whole_orbits : bool
        Keep a planet if its orbit crosses the field at *some* phase (its projected
        separation spans [a cos i, a] over an orbit) rather than at one of the drawn
        epochs: the population of dynamic completeness, which propagates each planet to
        every visit (:func:`yieldao.yields.revisits.dynamic_completeness_curves`). Needs
        ``n_epochs`` = 1; the entries then hold each planet at its first visit's phase.

    Notes
    -----
    Isotropic orientation: cos i uniform in [0, 1]; orbital phase theta uniform. For a
    circular orbit of radius a the projected separation is
    a sqrt(cos^2 theta + sin^2 theta cos^2 i) and the phase angle beta obeys
    cos beta = sin theta sin i.
    """
    n = check_integer("n_per_star", params.n_planets_per_star if n_per_star is None
                      else n_per_star, 1, 10_000_000)
    seed = params.seed if seed is None else seed
    if not (0 < params.hz_inner_au < params.hz_outer_au):
        raise InputError(f"hz_inner_au, hz_outer_au = {params.hz_inner_au}, "
                         f"{params.hz_outer_au}: need 0 < inner < outer")
    if params.radius_min_coeff_rearth / np.sqrt(params.hz_inner_au) >= params.radius_max_rearth:
        raise InputError("radius_min_coeff_rearth / sqrt(hz_inner_au) must stay below "
                         f"radius_max_rearth = {params.radius_max_rearth}")
    n_ep = check_integer("n_epochs", params.detection_epochs if n_epochs is None
                         else n_epochs, 1, 100)
    if whole_orbits and n_ep != 1:
        raise InputError(f"whole_orbits propagates each planet from one epoch; n_epochs = "
                         f"{n_ep} must be 1")
    lo, hi = field_arcsec
    rng = np.random.default_rng(seed)
    parts = []
    for start in range(0, len(catalog), _CHUNK_STARS):
        stars = np.arange(start, min(start + _CHUNK_STARS, len(catalog)))
        size = (stars.size, n)
        a_ee = np.exp(rng.uniform(np.log(params.hz_inner_au), np.log(params.hz_outer_au),
                                  size))
        r_min = params.radius_min_coeff_rearth / np.sqrt(a_ee)
        radius = np.exp(rng.uniform(np.log(r_min), np.log(params.radius_max_rearth)))
        cos_i = rng.uniform(0.0, 1.0, size)
        theta = rng.uniform(0.0, 2 * np.pi, size + (n_ep,))   # one phase per epoch
        a_au = a_ee * np.sqrt(catalog.lbol_lsun[stars])[:, None]
        orbit_arcsec = (a_au * AU_M / (catalog.distance_pc[stars][:, None] * PARSEC_M)
                        * ARCSEC_PER_RAD)
        proj, beta = orbit_geometry(theta, cos_i[..., None])
        sep = orbit_arcsec[..., None] * proj
        if whole_orbits:  # the orbit's projected separations span [a cos i, a]
            keep = (orbit_arcsec >= lo) & (orbit_arcsec * cos_i <= hi)
        else:             # in the field at some epoch
            keep = ((sep >= lo) & (sep <= hi)).any(axis=-1)
        si, _ = np.nonzero(keep)
        a_k, r_k = a_au[keep], radius[keep]
        fr = planet_flux_ratio(params.geometric_albedo, r_k[:, None] * EARTH_RADIUS_M,
                               a_k[:, None] * AU_M, beta[keep])
        # Kepler's third law; an unknown mass from the main-sequence L ~ M^4 (a choice)
        mass = catalog.mass_msun[stars[si]]
        mass = np.where(np.isfinite(mass) & (mass > 0), mass,
                        catalog.lbol_lsun[stars[si]] ** 0.25)
        period = a_k ** 1.5 / np.sqrt(mass)                              # [yr]
        parts.append((np.repeat(stars[si], n_ep), np.repeat(a_k, n_ep),
                      np.repeat(r_k, n_ep), beta[keep].ravel(), sep[keep].ravel(),
                      fr.ravel(), np.repeat(period, n_ep), np.repeat(cos_i[keep], n_ep),
                      theta[keep].ravel()))
    cols = [np.concatenate(c) for c in zip(*parts)]
    return EECPopulation(n_per_star=n, n_stars=len(catalog), star_index=cols[0].astype(np.int64),
                         semi_major_axis_au=cols[1], radius_rearth=cols[2],
                         phase_angle_rad=cols[3], separation_arcsec=cols[4],
                         flux_ratio=cols[5], seed=int(seed), n_epochs=n_ep,
                         whole_orbits=bool(whole_orbits), period_yr=cols[6],
                         cos_inclination=cols[7], orbit_phase_rad=cols[8])
