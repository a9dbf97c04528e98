"""Indentation rolling resistance of a belt's bottom cover passing an idler roll.

Model (the one-dimensional Winkler approach of Jonkers 1980, Lodewijks 1995, Wheeler 2003 and
Rudolphi & Reicks 2006, the last with a generalised Maxwell cover):

- The bottom cover (thickness h) is a bed of independent columns: no shear coupling between
  them (Winkler), each in uniaxial strain ε = δ/h under the stress σ of the cover law, whose
  parameters are read as moduli (Pa) and viscosities (Pa s) (EA → E, eta → η).
- The roll (radius R = D/2) is rigid; the belt moves at speed v past it, x along the travel
  from the roll's lowest point, so a column at x has time t = x/v and, in contact,
  δ(x) = δ0 − x²/(2R) (the parabola of the roll; x/R ≪ 1).
- A column enters stress-free at the front point x = −a (δ = 0, a = √(2Rδ0)): it has fully
  recovered since the previous roll. It leaves the roll at the rear point x = b where σ returns
  to 0 (0 < b ≤ a), and recovers freely afterwards.
- The load W is uniform across the contact width B: W = B ∫σ dx, σ(b) = 0 fix δ0 and b; the
  resistance is the horizontal resultant F = −B ∫σ x/R dx (reported positive), which equals
  the energy dissipated per metre of travel (checked in the tests).

The law enters through its relaxation spectrum G(t) = E∞ + Σ E_k exp(−t/τ_k) plus an
instantaneous viscosity η (E(s) → η s at large s: a Kelvin–Voigt dashpot): the same E(s) as
derive.material.modulus, taken numerically from the law's element tangents at rest (K + sC, the
internal coordinates condensed out by a generalised eigen-decomposition), so no sympy is needed.
For a parabolic strain history each exponential has a closed form (see `_stress`), evaluated
in a cancellation-free way; the load and resistance integrals use Gauss–Legendre panels graded
toward the front point, where exp(−(x + a)/(vτ)) varies fastest.

Limits. A law with a static modulus (E∞ > 0) gives F = 0 at v = 0 (elastic contact). A law
without one (maxwell, burgers) has a steady solution only at v > 0 and its indentation grows
without bound as v → 0 (a viscous bed: a ∝ v^(−1/2)); v = 0 is refused, and so is any
solution indented deeper than the cover (δ0 ≥ h). For such laws a column keeps a permanent
set after the roll, which this single-roll model (virgin column at entry) ignores.
WLF shift: log10 a_T = −C1 (T − T_ref)/(C2 + T − T_ref); every relaxation time and the
viscosity scale by a_T, so F(v, T) = F(v a_T, T_ref).

Closed forms (derived in tests/test_indentation.py): elastic, W = 2 E a³ B/(3 R h); Kelvin–Voigt
to first order in η, F = W η v/(E R); three-parameter solid E∞ ∥ (E1, τ) to first order in
E1/E∞, F = W (a/R)(E1/E∞) g(vτ/a), g(λ) = λ[1 + (3/2) λ (1 + λ)((λ − 1)(1 − e^(−2/λ)) −
2 e^(−2/λ))], largest (0.205) at vτ/a = 0.59. In the small-loss limit F ∝ W^(4/3) h^(1/3)
E^(−1/3) D^(−2/3) B^(−1/3) at a fixed loss tangent.

Sources: May, Morris & Atack (1959), "Rolling friction of a hard cylinder over a viscoelastic
material", J. Appl. Phys. 30; Jonkers (1980), "The indentation rolling resistance of belt
conveyors", Fördern und Heben 30; Lodewijks (1995), "The rolling resistance of conveyor belts",
Bulk Solids Handling 15; Wheeler (2003), PhD thesis, University of Newcastle; Rudolphi & Reicks
(2006), "Viscoelastic indentation and resistance to motion of conveyor belts using a generalized
Maxwell model of the backing material", Iowa State University Aerospace Engineering
Publications 141; Williams, Landel & Ferry (1955), J. Am. Chem. Soc. 77.
"""

from __future__ import annotations

import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from beltlab.rheology import Law


@dataclass(frozen=True)
class Cover:
    """A bottom cover: its law (moduli in Pa, viscosities in Pa s), thickness and WLF shift."""

    law: Law
    thickness: float  # m
    wlf: tuple[float, float, float] | None = None  # C1, C2 (K), T_ref (degC)
    temperature: float | None = None  # degC; needs wlf

    def __post_init__(self):
        if not isinstance(self.law, Law):
            raise ValueError(f"cover law must be a rheology Law instance, got {self.law!r}")
        if not (_finite(self.thickness) and self.thickness > 0):
            raise ValueError(f"cover thickness = {self.thickness!r}: must be a finite number > 0 (m)")
        if self.wlf is not None:
            if len(self.wlf) != 3 or not all(_finite(c) for c in self.wlf) or self.wlf[0] < 0 \
                    or self.wlf[1] <= 0:
                raise ValueError(f"cover wlf = {self.wlf!r}: must be (C1 >= 0, C2 > 0, T_ref), finite")
        if self.temperature is not None:
            if self.wlf is None:
                raise ValueError("cover temperature needs the WLF constants (C1, C2, T_ref)")
            if not _finite(self.temperature) or self.wlf[1] + self.temperature - self.wlf[2] <= 0:
                raise ValueError(f"cover temperature = {self.temperature!r}: must be finite with "
                                 f"C2 + T - T_ref > 0, i.e. T > {self.wlf[2] - self.wlf[1]:g} degC")

    def shift(self) -> float:
        """The WLF shift factor a_T (1 without WLF or temperature)."""
        if self.wlf is None or self.temperature is None:
            return 1.0
        c1, c2, t_ref = self.wlf
        dt = self.temperature - t_ref
        return 10.0 ** (-c1 * dt / (c2 + dt))


def _finite(v) -> bool:  # numpy scalars too, but not booleans
    return isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_)) and math.isfinite(v)


@dataclass(frozen=True)
class Spectrum:
    """G(t) = equilibrium + Σ moduli·exp(−t/times), plus an instantaneous viscosity (Pa, s, Pa s)."""

    equilibrium: float
    moduli: np.ndarray
    times: np.ndarray
    viscosity: float

    def relaxation(self, t) -> np.ndarray:
        t = np.asarray(t, float)[..., None]
        return self.equilibrium + (self.moduli * np.exp(-t / self.times)).sum(-1)

    def modulus(self, s) -> np.ndarray:
        """E(s) (Laplace); E*(ω) = modulus(1j ω)."""
        s = np.asarray(s, complex)[..., None]
        return self.equilibrium + self.viscosity * s[..., 0] + (self.moduli * s * self.times
                                                                / (1 + s * self.times)).sum(-1)

    def shifted(self, a_t: float) -> Spectrum:
        return Spectrum(self.equilibrium, self.moduli, self.times * a_t, self.viscosity * a_t)


def spectrum(law: Law) -> Spectrum:
    return _spectrum(type(law), tuple(law.values.values()))


@functools.lru_cache(maxsize=128)
def _spectrum(cls: type[Law], values: tuple) -> Spectrum:
    from scipy.linalg import eigh

    from beltlab.derive.kernels import load

    k = load(cls)
    if not k.linear:
        raise ValueError(f"law {cls.name!r} is nonlinear: the indentation model needs a linear law")
    n = k.size
    args = [0.0] * (2 * n) + [1.0, *values]  # at rest, element length 1: per unit strain
    K = np.array(k.stiffness(*args), float).reshape(n, n)
    C = np.array(k.damping(*args), float).reshape(n, n)
    if n == 1:
        return Spectrum(float(K[0, 0]), np.zeros(0), np.ones(0), float(C[0, 0]))
    # K_qq φ = λ C_qq φ with φᵀC_qq φ = 1: E(s) = K00 + s C00 − Σ (u + s w)²/(s + λ).
    try:
        lam, phi = eigh(K[1:, 1:], C[1:, 1:])
    except np.linalg.LinAlgError:
        raise ValueError(f"law {cls.name!r}: the internal dashpots are not positive definite") from None
    u, w = phi.T @ K[1:, 0], phi.T @ C[1:, 0]
    c = u - w * lam  # (u + s w) at s = −λ: the residue's root
    scale = max(abs(K[0, 0]), 1e-300)
    if np.any((lam <= 0) & (c**2 > 1e-12 * scale * np.maximum(np.abs(lam), 1e-300))):
        raise ValueError(f"law {cls.name!r} has an internal mode without stiffness: no relaxation spectrum")
    keep = (lam > 0) & (c**2 / np.where(lam > 0, lam, 1) > 1e-14 * scale)
    moduli, times = c[keep] ** 2 / lam[keep], 1 / lam[keep]
    e_inf = K[0, 0] - np.sum(u[lam > 0] ** 2 / lam[lam > 0])
    eta = C[0, 0] - np.sum(w**2)
    e_inf = 0.0 if abs(e_inf) < 1e-12 * scale else e_inf
    eta = 0.0 if abs(eta) < 1e-12 * max(abs(C[0, 0]), 1e-300) else eta
    if e_inf < 0 or eta < 0:
        raise ValueError(f"law {cls.name!r} is not passive (E_inf = {e_inf:g}, eta = {eta:g})")
    order = np.argsort(times)
    return Spectrum(float(e_inf), moduli[order], times[order], float(eta))


# -- the column stress for the parabolic strain history --------------------------------------
def _phi_psi(z):
    """φ = (1 − e^−z)/z and ψ = (1 − e^−z − z e^−z)/z², both without cancellation (z ≥ 0)."""
    z = np.asarray(z, float)
    small = z < 0.5
    zs = np.where(small, z, 0.0)
    psi_s, term = np.zeros_like(z), np.ones_like(z)
    for m in range(2, 18):  # ψ = Σ_{m≥2} (−1)^m (m−1) z^(m−2)/m!; term = z^(m−2)/m! · 2
        psi_s += (-1) ** m * (m - 1) * term / 2
        term = term * zs / (m + 1)
    phi_s = np.where(zs > 0, -np.expm1(-zs) / np.where(zs > 0, zs, 1.0), 1.0)
    zl = np.where(small, 1.0, z)
    phi = np.where(small, phi_s, -np.expm1(-zl) / zl)
    psi = np.where(small, psi_s, (-np.expm1(-zl) - zl * np.exp(-zl)) / zl**2)
    return phi, psi


def _stress(xh, mu, nu, sp: Spectrum):
    """σ/ε0 at x̂ = x/a, ε0 = δ0/h; mu = a/(v τ_k) (…, K), nu = η v/a.

    Strain ε0(1 − x̂²) from x̂ = −1; an arm E_k e^(−t/τ) gives, with ŝ = x̂ + 1,
    σ_k/ε0 = −2 E_k ŝ [x̂ φ(μŝ) − ŝ ψ(μŝ)] (the hereditary integral in closed form)."""
    s = xh + 1.0
    phi, psi = _phi_psi(mu * s[..., None])
    arms = -2.0 * (sp.moduli * s[..., None] * (xh[..., None] * phi - s[..., None] * psi)).sum(-1)
    return sp.equilibrium * (1.0 - xh**2) + arms - 2.0 * nu * xh


_GL_X, _GL_W = np.polynomial.legendre.leggauss(16)
_BREAKS = np.concatenate([[0.0], np.logspace(-9, 0, 19)])  # of ŝ/(1 + r): graded to the front


def _nodes(r):
    """Quadrature nodes x̂ and weights on [−1, r] for each r (shape (n,) → (n, N))."""
    lo, hi = _BREAKS[:-1], _BREAKS[1:]
    t = (lo[:, None] + (hi - lo)[:, None] * (_GL_X + 1) / 2).ravel()
    wt = ((hi - lo)[:, None] / 2 * _GL_W).ravel()
    length = (1.0 + r)[:, None]
    return length * t - 1.0, length * wt


def _bracketed(f, lo, hi, flo, fhi, xtol):
    """Roots of f (elementwise) in [lo, hi] with f(lo), f(hi) of opposite signs: the Illinois method
    (regula falsi that halves a stale end's value), so it keeps the bracket and converges fast."""
    side = np.zeros(lo.shape, int)
    x, done = 0.5 * (lo + hi), np.zeros(lo.shape, bool)
    for _ in range(200):
        new = hi - fhi * (hi - lo) / (fhi - flo)
        new = np.where(np.isfinite(new) & (new >= np.minimum(lo, hi)) & (new <= np.maximum(lo, hi)), new,
                       0.5 * (lo + hi))
        # converged: a step below xtol, or the secant lands on an end (the bracket is at rounding)
        done |= (np.abs(new - x) <= xtol) | (new == lo) | (new == hi) | (np.abs(hi - lo) <= xtol)
        x = np.where(done, x, new)
        if done.all():
            break
        fx = f(x)
        done |= fx == 0
        same = (np.sign(fx) == np.sign(flo)) & ~done
        other = ~same & ~done
        fhi = np.where(same & (side == 1), fhi / 2, fhi)  # the same end moved twice: halve the other's f
        flo = np.where(other & (side == -1), flo / 2, flo)
        lo, flo = np.where(same, x, lo), np.where(same, fx, flo)
        hi, fhi = np.where(other, x, hi), np.where(other, fx, fhi)
        side = np.where(same, 1, np.where(other, -1, side))
    return x


def _rear(mu, nu, sp: Spectrum):
    """The rear point r = b/a: σ(r) = 0 on (0, 1], where σ falls (every speed at once)."""
    n = mu.shape[0]
    lo, hi = np.zeros(n), np.ones(n)
    flo, fhi = _stress(lo, mu, nu, sp), _stress(hi, mu, nu, sp)
    done = fhi >= 0  # elastic to rounding: leaves at x = a
    fhi = np.where(done, -1.0, fhi)
    r = _bracketed(lambda x: np.where(done, -1.0, _stress(x, mu, nu, sp)), lo, hi, flo, fhi, 1e-15)
    return np.where(done, 1.0, r)


def _integrals(a, v, sp: Spectrum):
    """r, ∫σ̂ dx̂ and ∫σ̂ x̂ dx̂ over [−1, r] at contact half-lengths a (speeds v > 0)."""
    mu = a[:, None] / (v[:, None] * sp.times)
    nu = sp.viscosity * v / a
    r = _rear(mu, nu, sp)
    xh, wt = _nodes(r)
    sig = _stress(xh, mu[:, None, :], nu[:, None], sp)
    return r, (sig * wt).sum(-1), (sig * xh * wt).sum(-1), (xh, wt, sig, mu, nu)


@dataclass(frozen=True)
class Contact:
    """The steady contact at each speed: x from the roll's lowest point, in the travel direction."""

    speed: np.ndarray  # m/s
    front: np.ndarray  # a, m: the column enters at x = −a
    rear: np.ndarray  # b, m: it leaves at x = b
    depth: np.ndarray  # δ0, m
    resistance: np.ndarray  # F, N (opposing motion, positive)
    dissipation: np.ndarray  # J per metre of travel, from the arms' dashpots and what they store at b
    cover_spectrum: Spectrum  # shifted to the cover's temperature
    radius: float
    thickness: float

    def pressure(self, x, k: int = 0) -> np.ndarray:
        """σ (Pa) at positions x (m) at speed index k; 0 outside the contact."""
        x = np.asarray(x, float)
        a, v, sp = self.front[k], self.speed[k], self.cover_spectrum
        if a == 0:  # no load
            return np.zeros_like(x)
        eps0 = self.depth[k] / self.thickness
        xh = x / a
        if v == 0:
            sig = sp.equilibrium * (1 - xh**2)
        else:
            sig = _stress(xh, a / (v * sp.times), sp.viscosity * v / a, sp)
        return np.where((x >= -a) & (x <= self.rear[k]), eps0 * sig, 0.0)


def solve(cover: Cover, diameter: float, load: float, width: float, speed) -> Contact:
    """The contact (front and rear points, depth, resistance, dissipation) at belt speeds ``speed``."""
    for name, value in (("diameter", diameter), ("width", width)):
        if not (_finite(value) and value > 0):
            raise ValueError(f"{name} = {value!r}: must be a finite number > 0")
    if not (_finite(load) and load >= 0):
        raise ValueError(f"load = {load!r}: must be a finite number >= 0 (N)")
    v = np.atleast_1d(np.asarray(speed, float)).ravel()
    if not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"speed = {speed!r}: speeds must be finite and >= 0 (m/s)")
    sp = spectrum(cover.law).shifted(cover.shift())
    R, h = diameter / 2, cover.thickness
    target = 2 * R * h * load / width  # = a³ ∫σ̂ dx̂
    a, r = np.zeros_like(v), np.ones_like(v)
    wh, mh = np.zeros_like(v), np.zeros_like(v)
    diss = np.zeros_like(v)
    still = v == 0
    if load > 0 and np.any(still):
        if sp.equilibrium <= 0:
            raise ValueError(f"law {cover.law.name!r} has no static stiffness: at v = 0 there is no steady "
                             "contact (the indentation grows without bound as v -> 0); give speeds > 0")
        a[still] = (3 * target / (4 * sp.equilibrium)) ** (1 / 3)
        wh[still] = 4 * sp.equilibrium / 3
    moving = ~still
    if load > 0 and np.any(moving):
        m = moving
        a[m], r[m], wh[m], mh[m], diss[m] = _solve_moving(v[m], target, sp, R, h)
    depth = a**2 / (2 * R)
    if np.any(depth >= h):
        k = int(np.argmax(depth >= h))
        raise ValueError(f"at v = {v[k]:g} m/s the roll would indent {depth[k]:.3g} m, deeper than the cover "
                         f"({h:g} m): the linear Winkler model does not hold there")
    force = -width * a**4 / (2 * R**2 * h) * mh + 0.0  # + 0.0: an elastic contact gives 0, not −0
    energy = width * h * diss
    return Contact(v, a, r * a, depth, force, energy, sp, R, h)


def _solve_moving(v, target, sp: Spectrum, R, h):
    """Contact half-lengths a with a³ ∫σ̂ = target, every speed at once."""
    def load_of(a):
        return a**3 * _integrals(a, v, sp)[1]

    g0 = sp.equilibrium + sp.moduli.sum()
    a0 = np.full_like(v, (3 * target / (4 * g0)) ** (1 / 3) if g0 > 0 else h)
    lo, hi = a0 / 1.5, a0 * 1.5
    flo, fhi = np.log(load_of(lo) / target), np.log(load_of(hi) / target)
    for _ in range(80):  # widen until the load is bracketed
        up, down = fhi < 0, flo > 0
        if not (up.any() or down.any()):
            break
        hi, lo = np.where(up, hi * 4, hi), np.where(down, lo / 4, lo)
        if np.any(hi**2 / (2 * R) > 4 * h):
            k = int(np.argmax(hi**2 / (2 * R) > 4 * h))
            raise ValueError(f"at v = {v[k]:g} m/s no contact shallower than the cover carries the load: the "
                             "law is too soft (or has no static stiffness at this low speed)")
        flo = np.where(down, np.log(load_of(lo) / target), flo)
        fhi = np.where(up, np.log(load_of(hi) / target), fhi)
    else:
        raise ValueError("could not bracket the contact length")
    # the load grows like a³: in log a it is nearly linear, so regula falsi converges in a few steps
    log_a = _bracketed(lambda x: np.log(load_of(np.exp(x)) / target), np.log(lo), np.log(hi), flo, fhi, 1e-14)
    a = np.exp(log_a)
    r, wh, mh, (xh, wt, sig, mu, nu) = _integrals(a, v, sp)
    return a, r, wh, mh, _dissipated(a, r, xh, wt, mu, nu, sp, R, h)


def _dissipated(a, r, xh, wt, mu, nu, sp: Spectrum, R, h):
    """Energy per unit volume a column loses: its dashpots' work in contact plus all it stores at
    lift-off (recovered freely afterwards, so dissipated too); canonical Maxwell arms."""
    eps0 = a**2 / (2 * R * h)
    s = xh + 1.0
    phi, psi = _phi_psi(mu[:, None, :] * s[..., None])
    arm = -2.0 * sp.moduli * s[..., None] * (xh[..., None] * phi - s[..., None] * psi)  # σ_k/ε0
    # ∫σ_k²/η_k dt = (a/(v τ_k E_k)) ∫σ_k² dx̂ and ∫η ε̇² dt = η v a⁻¹ (2 ε0)² ∫x̂² dx̂
    inside = (mu[:, None, :] / np.where(sp.moduli > 0, sp.moduli, 1) * arm**2).sum(-1)
    contact = eps0**2 * ((inside + 4 * nu[:, None] * xh**2) * wt).sum(-1)
    rh = r
    s_b = rh + 1.0
    phi_b, psi_b = _phi_psi(mu * s_b[:, None])
    arm_b = -2.0 * sp.moduli * s_b[:, None] * (rh[:, None] * phi_b - s_b[:, None] * psi_b)
    stored = eps0**2 * (0.5 * sp.equilibrium * (1 - rh**2) ** 2
                        + (arm_b**2 / (2 * np.where(sp.moduli > 0, sp.moduli, 1))).sum(-1))
    return contact + stored


def resistance(cover: Cover, diameter: float, load: float, width: float, speed) -> np.ndarray:
    """Indentation rolling resistance per roll (N) at belt speeds ``speed`` (m/s, array >= 0) for a roll
    of ``diameter`` (m) under vertical ``load`` (N) spread evenly over the contact ``width`` (m)."""
    shape = np.shape(speed)
    return solve(cover, diameter, load, width, speed).resistance.reshape(shape)
