"""scipy's adaptive BDF, Radau and LSODA on the first-order form of the system.

State: the free DOFs with mass (x, v) and the massless ones (x only); the
prescribed DOFs are eliminated.  A massless DOF's rate follows from its
first-order equation F_q(x, v) = 0.  The Jacobian is analytic and sparse,
assembled from the system's tangents; LSODA takes it dense.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sps
import scipy.sparse.linalg as spla

from beltlab.integrators.base import INF, TINY, Integrator, IntegratorError, State, register


class ScipyIVP(Integrator):
    """Adaptive: ``dt`` is only the output spacing; ``solve`` visits the output times."""

    method: str
    options = {"rtol": 1e-8, "atol": 1e-10, "newton_rtol": 1e-12, "newton_atol": 1e-14,
               "newton_max_iter": 30}
    ranges = {**Integrator.ranges, "rtol": (TINY, INF, "must be > 0"), "atol": (TINY, INF, "must be > 0")}

    def __init__(self, system, dt, **options):
        super().__init__(system, dt, **options)
        self.m, self.q = self.massive, self.massless
        M_mm = self.M[self.m][:, self.m].tocsc()
        if (M_mm - sps.diags(M_mm.diagonal())).nnz:
            raise IntegratorError(f"{self.name}: needs a lumped (diagonal) mass matrix")
        self._inv_mass = 1 / M_mm.diagonal()
        self.evaluations = 0
        self._rates_lu = None
        self.progress = None  # None: a bar on simulated time only on a terminal; False: none
        self._bar = None

    # -- the first-order form --------------------------------------------------------------
    def _unpack(self, t, y):
        n_m, n_q = len(self.m), len(self.q)
        x = np.zeros(self.system.n_dof)
        v = np.zeros(self.system.n_dof)
        a = np.zeros(self.system.n_dof)
        x[self.fixed], v[self.fixed], a[self.fixed] = self._motion(t)
        x[self.m], v[self.m], x[self.q] = y[:n_m], y[n_m:2 * n_m], y[2 * n_m:2 * n_m + n_q]
        return x, v, a

    def _rates(self, t, x, v):
        """Massless rates from F_q(x, v) = 0: Newton on the damping block, whose
        factorisation is kept while corrections shrink fast (it is constant for
        a dissipation quadratic in the rates)."""
        q = self.q
        if len(q) == 0:
            return
        last = np.inf
        for _ in range(int(self.opts["newton_max_iter"])):
            Fq = self.system.force(t, x, v)[q]
            size = np.max(np.abs(Fq))
            if self._rates_lu is None or size > 0.1 * last:
                C = sps.csr_matrix(self.system.tangents(t, x, v)[1])[q][:, q].tocsc()
                self._rates_lu = spla.splu(C)
            dv = self._rates_lu.solve(Fq)
            v[q] += dv
            if np.max(np.abs(dv)) <= self.opts["newton_rtol"] * np.max(np.abs(v)) + self.opts["newton_atol"]:
                return
            last = size
        raise IntegratorError(f"{self.name}: internal rates did not converge at t = {t:.6g} s")

    def full_state(self, t, y):
        x, v, a = self._unpack(t, y)
        self._rates(t, x, v)
        F = self.system.force(t, x, v)
        a[self.m] = self._inv_mass * (F[self.m] - (self.M @ a)[self.m])
        return x, v, a

    def rhs(self, t, y):
        self.evaluations += 1
        if self._bar is not None and t > self._bar.n:  # the bar follows the furthest time tried
            self._bar.update(t - self._bar.n)
        x, v, a = self.full_state(t, y)
        return np.concatenate([v[self.m], a[self.m], v[self.q]])

    def jacobian(self, t, y):
        x, v, _ = self.full_state(t, y)
        K, C = (sps.csr_matrix(A) for A in self.system.tangents(t, x, v))
        m, q = self.m, self.q
        cols = np.concatenate([m, q])  # x columns in state order (x_m, x_q); v_m separately
        Kx, Cm = K[:, cols], C[:, m]
        if len(q):
            Cqq_inv = sps.csr_matrix(spla.inv(C[q][:, q].tocsc()))
            dvq_dx = -Cqq_inv @ Kx[q]
            dvq_dvm = -Cqq_inv @ Cm[q]
            Cmq = C[m][:, q]
            dF_dx = -Kx[m] - Cmq @ dvq_dx
            dF_dvm = -Cm[m] - Cmq @ dvq_dvm
        else:
            dF_dx, dF_dvm = -Kx[m], -Cm[m]
        Minv = sps.diags(self._inv_mass)
        n_m, n_q = len(m), len(q)
        # columns in state order (x_m, v_m, x_q)
        dx_dot = sps.hstack([sps.csr_matrix((n_m, n_m)), sps.identity(n_m), sps.csr_matrix((n_m, n_q))])
        dv_dot = sps.hstack([Minv @ dF_dx[:, :n_m], Minv @ dF_dvm, Minv @ dF_dx[:, n_m:]])
        blocks = [dx_dot, dv_dot]
        if n_q:
            blocks.append(sps.hstack([dvq_dx[:, :n_m], dvq_dvm, dvq_dx[:, n_m:]]))
        J = sps.vstack(blocks).tocsc()
        return J.toarray() if self.method == "LSODA" else J

    def pack(self, s: State) -> np.ndarray:
        return np.concatenate([s.x[self.m], s.v[self.m], s.x[self.q]])

    def solve(self, s: State, times: np.ndarray, observe) -> State:
        from scipy.integrate import solve_ivp  # here: its import costs a run that does not use it
        from tqdm import tqdm

        with tqdm(total=float(times[-1]), initial=float(s.t), unit="s", unit_scale=False, leave=False,
                  mininterval=0.5, desc=f"{self.name} (simulated time)",
                  bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} s "
                             "[{elapsed}<{remaining}]",
                  disable=None if self.progress is None else not self.progress) as self._bar:
            try:
                res = solve_ivp(self.rhs, (s.t, times[-1]), self.pack(s), method=self.method, t_eval=times,
                                jac=self.jacobian, rtol=self.opts["rtol"], atol=self.opts["atol"])
            finally:
                self._bar = None
        if not res.success:
            reached = res.t[-1] if len(res.t) else s.t
            raise IntegratorError(f"{self.name}: {res.message} (t = {reached:.6g} s)")
        for k, (t, y) in enumerate(zip(res.t, res.y.T, strict=True)):
            x, v, a = self.full_state(t, y)
            s = State(float(t), x, v, a, iterations=0)
            observe(k, s)
        self.stats = {"nfev": res.nfev, "njev": res.njev, "nlu": res.nlu}
        return s


for _name, _method in (("bdf", "BDF"), ("radau", "Radau"), ("lsoda", "LSODA")):
    register(type(f"Scipy{_method}", (ScipyIVP,), {"name": _name, "method": _method,
                                                    "__doc__": f"solve_ivp(method={_method!r})"}))
