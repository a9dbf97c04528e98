"""Drive forces that depend on the belt state, as a ``Ring.controller``.

- a motor on its torque–speed curve (mode = "torque" with ``torque_curve``):
  F(v) = η·T(ω_m)·i/R at the pulley, ω_m = v·i/R, T linear between the points;
- a fluid coupling (mode = "coupling") between a motor whose speed follows the start profile
  and the pulley: F = F_n·(v_m/V)²·φ(s), slip s = (v_m - v_0)/v_m, φ(s) = k·tanh(atanh(1/k)·s/s_n)
  so that φ(s_n) = 1 and φ → k, the start factor, at stall (the hydrodynamic torque grows with
  the square of the motor speed; near nominal slip it is linear in the slip);
- a VFD speed controller (mode = "controlled"): one PI loop on the first drive's
  pulley, u = kp·(v_ref - v_0) + ki·(x_ref - x_0), so its integral state is the
  position error and needs no extra DOF.  Drive i applies share_i·u from its
  ``delay`` on, smoothly saturated as max_force_i·tanh(share_i·u/max_force_i).
  Without ``anti_windup`` the position error keeps growing while a drive saturates, and the
  belt overshoots the reference speed afterwards to make it up; with it, the integral term
  ki·(x_ref - x_0) is clamped to the drives' total max_force (integrator clamping).

Each controller also carries its explicit form as ``compiled_form`` (the ``drive`` of
``integrators.compiled.LinearForm``: kind, source DOF, DOFs, constants, time-dependent numbers),
so that the compiled loop evaluates the same forces and tangents without calling back here.
Each takes ``tangents=False`` to give its force alone, (f, None, None): a sample needs no more.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sps

from beltlab.experiments import profiles
from beltlab.experiments.errors import BeltlabError


def belt_force_curve(drive: dict):
    """v -> (F, dF/dv) of a motor on its torque–speed curve, seen as a belt force at the pulley.

    Between the points T(ω) is linear; below standstill it holds the locked-rotor torque,
    beyond the last point it continues along the last segment.
    """
    rpm, T = np.array(drive.torque_curve, dtype=float).T
    w = rpm * 2 * np.pi / 60
    ratio = drive.gear_ratio / drive.pulley_radius  # ω_m per belt speed, 1/m
    eta = drive.efficiency
    slopes = np.diff(T) / np.diff(w)

    def force(v: float) -> tuple[float, float]:
        wm = v * ratio
        if wm <= 0:
            return eta * T[0] * ratio, 0.0
        k = min(int(np.searchsorted(w, wm, side="right")) - 1, len(slopes) - 1)
        return eta * (T[k] + slopes[k] * (wm - w[k])) * ratio, eta * slopes[k] * ratio**2
    return force


def _pattern(rows, cols, n: int):
    """values -> the n×n CSR matrix with them at (rows, cols), the structure built once: a
    matrix from coordinates costs 70 µs a call, more than a compiled chunk of steps."""
    rows, cols = np.asarray(rows, dtype=np.int32), np.asarray(cols, dtype=np.int32)
    order = np.lexsort((cols, rows))
    indptr = np.r_[0, np.cumsum(np.bincount(rows, minlength=n))].astype(np.int32)
    indices = cols[order]

    def at(values):
        data = np.broadcast_to(np.asarray(values, dtype=float), rows.shape)[order]
        return sps.csr_matrix((data, indices, indptr), shape=(n, n))
    return at


def motor(drive: dict, n: int):
    """The torque-curve motor on node 0 as a controller: a velocity tangent only."""
    force = belt_force_curve(drive)
    zero, head = sps.csr_matrix((n, n)), _pattern([0], [0], n)

    def control(t, x, v, tangents=True):
        F, dF = force(float(v[0]))
        f = np.zeros(n)
        f[0] = F
        return (f, zero, head(-dF)) if tangents else (f, None, None)
    rpm, T = np.array(drive.torque_curve, dtype=float).T
    ratio = drive.gear_ratio / drive.pulley_radius
    control.compiled_form = {"kind": "table", "source": 0, "dofs": np.array([0]), "params": None,
                             "static": np.r_[ratio, drive.efficiency, rpm * 2 * np.pi / 60, T]}
    return control


def coupling(drive: dict, n: int):
    """The fluid coupling on node 0 as a controller: a velocity tangent only."""
    shape = profiles.make(drive)
    V, Fn, sn, k = drive.speed, drive.nominal_force, drive.slip, drive.start_factor
    gain = np.arctanh(1 / k) / sn
    zero, head = sps.csr_matrix((n, n)), _pattern([0], [0], n)

    def control(t, x, v, tangents=True):
        vm = max(float(shape(t)[1]), 1e-9)  # the motor at rest transmits nothing
        th = np.tanh(gain * (vm - v[0]) / vm)
        scale = Fn * (vm / V) ** 2
        f = np.zeros(n)
        f[0] = scale * k * th
        if not tangents:
            return f, None, None
        dF = -scale * k * (1 - th**2) * gain / vm
        return f, zero, head(-dF)

    def params(t):  # at the stage times t, a row each
        vm = np.maximum(shape(t)[1], 1e-9)
        return np.column_stack([vm, Fn * (vm / V) ** 2])
    params.vectorized = True
    control.compiled_form = {"kind": "coupling", "source": 0, "dofs": np.array([0]), "params": params,
                             "static": np.array([gain, k])}
    return control


def _saturate(a: np.ndarray, limit: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, dF/da): a itself where there is no limit, else limit·tanh(a/limit)."""
    free = np.isinf(limit)
    scale = np.where(free, 1.0, limit)
    th = np.tanh(np.where(free, 0.0, a / scale))
    return np.where(free, a, scale * th), np.where(free, 1.0, 1 - th**2)


def shared(u: float, shares: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Each drive's force for a total demand u (all drives running)."""
    return _saturate(shares * u, limits)[0]


def reference(cfg, demand: float = 0.0):
    """t -> (x_ref, v_ref) of the controller.  A start follows the start profile; a stop
    ramps from the design speed to 0 over stop_time by the same profile's shape, with the
    position offset demand/ki that holds the running demand at t = 0."""
    d = cfg.drive
    shape = d.motion()
    if d.action == "start":
        return lambda t: shape(t)[:2]
    V, offset = d.speed, demand / d.ki

    def ramp(t):
        x, v, _ = shape(t)
        return offset + V * t - x, V - v
    return ramp


def shares_and_limits(cfg) -> tuple[np.ndarray, np.ndarray]:
    return (np.array([u.share for u in cfg.drives]),
            np.array([u.max_force or np.inf for u in cfg.drives]))


def running_demand(cfg, resistance: float) -> float:
    """The total demand u that makes the drives deliver ``resistance`` together (negative on a
    decline that drives the belt)."""
    shares, limits = shares_and_limits(cfg)
    if abs(resistance) >= limits.sum():
        raise BeltlabError(f"the drives' max_force (together {limits.sum():g} N) cannot hold the steady "
                           f"running resistance {resistance:g} N")
    from scipy.optimize import brentq  # here: its import costs every run ~0.15 s

    def gap(u):
        return shared(u, shares, limits).sum() - resistance
    # Saturation makes the sum approach its limit slowly: widen the bracket until it holds the root.
    edge = np.sign(resistance) * 2 * abs(resistance) / shares.min()
    while np.sign(gap(edge)) == np.sign(gap(0.0)) and gap(0.0) != 0:
        edge *= 2
    return brentq(gap, *sorted((0.0, edge)))


def speed_controller(cfg, nodes: np.ndarray, n: int, resistance: float):
    """The PI controller of mode = 'controlled' on the drive nodes; ``resistance`` is the steady
    running resistance, needed to start a stop from running."""
    d = cfg.drive
    kp, ki = d.kp, d.ki
    shares, limits = shares_and_limits(cfg)
    delays = np.array([u.delay for u in cfg.drives])
    if d.action == "start" and resistance >= limits.sum():
        warnings.warn(f"the drives' max_force (together {limits.sum():g} N) is below the running "
                      f"resistance {resistance:g} N: the belt cannot reach the design speed", stacklevel=3)
    ref = reference(cfg, running_demand(cfg, resistance) if d.action == "stop" else 0.0)
    tangent = _pattern(nodes, np.zeros(len(nodes)), n)  # every force depends on the first drive's state
    # anti-windup by clamping: the integral term never asks for more than all drives can give
    clamp = limits.sum() if d.anti_windup else np.inf

    def control(t, x, v, tangents=True):
        x_ref, v_ref = ref(t)
        integral = ki * (float(x_ref) - x[0])
        held = abs(integral) >= clamp
        u = kp * (float(v_ref) - v[0]) + float(np.clip(integral, -clamp, clamp))
        on = (t >= delays).astype(float)
        F, dF = _saturate(shares * u, limits)
        f = np.zeros(n)
        f[nodes] = on * F
        if not tangents:
            return f, None, None
        slope = on * dF * shares  # dF_i/du
        return f, tangent(slope * (0.0 if held else ki)), tangent(slope * kp)

    def params(t):  # at the stage times t, a row each
        x_ref, v_ref = ref(t)
        return np.column_stack([x_ref, v_ref, (t[:, None] >= delays).astype(float)])
    params.vectorized = True
    control.compiled_form = {"kind": "pi", "source": 0, "dofs": np.asarray(nodes), "params": params,
                             "static": np.r_[kp, ki, shares, limits, clamp]}
    return control


HOLDBACK_DAMPING = 1e9  # N s/m against reverse motion: 100 kN of rollback reverses at 0.15 mm/s
HOLDBACK_SPEED = 1e-4  # m/s: the clutch engages fully over this reverse speed


def holdback(nodes: np.ndarray, n: int):
    """One-way clutches on ``nodes``: a stiff damper against reverse motion, none forwards,
    f = c·v_h·h(-v/v_h) with h(z) = 0 (z <= 0), z²/2 (0 < z < 1), z - 1/2 (z >= 1).  Its force
    never falls as the pulley speeds backwards (df/dv = -c·min(max(z, 0), 1) <= 0: no negative
    damping anywhere, which a tanh blend of -c·v has just forwards of rest and where Newton then
    failed at every breakaway), and its tangent is continuous."""
    rows = np.asarray(nodes, dtype=int)
    zero, tangent = sps.csr_matrix((n, n)), _pattern(rows, rows, n)

    def control(t, x, v, tangents=True):
        z = -v[rows] / HOLDBACK_SPEED
        engaged = np.clip(z, 0.0, 1.0)
        f = np.zeros(n)
        f[rows] = HOLDBACK_DAMPING * HOLDBACK_SPEED * np.where(z >= 1.0, z - 0.5, 0.5 * engaged**2)
        if not tangents:
            return f, None, None
        return f, zero, tangent(HOLDBACK_DAMPING * engaged)  # -df/dv
    return control


def switched_off(control, t0: float, n: int):
    """A controller whose drives lose power at ``t0``: no force (nor tangent) from then on."""
    zero = sps.csr_matrix((n, n))

    def off(t, x, v, tangents=True):
        if t < t0:
            return control(t, x, v, tangents)
        return (np.zeros(n), zero, zero) if tangents else (np.zeros(n), None, None)
    return off


def _sum(a, b):
    """Two controllers acting together."""
    def control(t, x, v, tangents=True):
        (fa, Ka, Ca), (fb, Kb, Cb) = a(t, x, v, tangents), b(t, x, v, tangents)
        return (fa + fb, Ka + Kb, Ca + Cb) if tangents else (fa + fb, None, None)
    return control


def make(cfg, nodes: np.ndarray, n: int, resistance: float):
    """The controller a config's drives need, or None: the drive kind's own and the holdbacks."""
    held = [u.node for u in cfg.drives if u.holdback]
    own = cfg.drive.controller(cfg, nodes, n, resistance)
    if not held or cfg.drive.prescribed:  # a prescribed pulley needs no holdback
        return own
    return holdback(np.array(held), n) if own is None else _sum(own, holdback(np.array(held), n))
