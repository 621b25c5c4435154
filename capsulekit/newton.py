"""Steady states by Newton–Krylov: the stationary equation of a confined capsule solved directly.

At a steady state in a channel the membrane is at rest in the frame of its centroid (a centred,
mirror-symmetric capsule cannot tank-tread: physics.md §4), so its nodes solve

    F(x) = u(x) − v_o(x) e_z = 0,

the velocity of :class:`~capsulekit.flow.CapsuleFlow` in its comoving, volume-corrected frame. F has two
null directions, both exact symmetries of the steady problem: a translation along the axis, and the
family of steady states of other volumes; and its range lacks the two matching directions (the volume
flux and the centroid's axial velocity are removed by the frame). The solver finds the zero of

    G(x) = F(x) + ((V₀ − V(x))/A(x)) n̂ + (z₀ − z_c(x)) e_z,

whose extra terms restore the start's volume V₀ and axial position z₀ along exactly those two
directions: G = 0 if and only if F = 0, V = V₀ and z_c = z₀, and G's Jacobian is regular where F's
is regular on the constraint set. V₀ is the start shape's volume, as a time-stepped run keeps it.

**The transient, then Newton.** A start far from its steady state (the sphere at rest, |u| ~ V) is
time-stepped by the fallback integrator (RKC2) until the largest node speed is below ``switch_speed``
(0.2 V): explicit steps follow a transient well, and Newton's linear model does not hold that far out.
A continued chart case (its neighbour's steady shape) usually starts below it. Newton then takes the
slow exponential tail that the time steps cannot shortcut (docs/benchmarks.md, "Steady-state
extrapolation on RKC2": the stop window alone is 85–97 evaluations a case).

**Newton–Krylov.** Each Newton step solves J δx = −G by GMRES, J v taken as a forward difference of G
(one velocity evaluation per Krylov iteration), with a backtracking line search on ‖G‖₂ and each node's
move limited to ``max_displacement``. The unknowns are the free components of one node of each mirror
orbit (:mod:`capsulekit.bem.mirror`), a quarter of the shape, the subspace the time-stepped run keeps
the shape in too.

**Preconditioner** (right-preconditioned GMRES). The membrane's stiffness spreads J's spectrum over
ρ ≈ G_s/(μ h) down to O(V/ℓ) (:mod:`capsulekit.rkc`): unpreconditioned, GMRES stalls (measured at NH
a/ℓ 1.0, Ca 0.05 → 0.06, 2562 nodes: 23–294 iterations a step, 1047 evaluations where RKC2 needs 297).
The preconditioner is the Jacobian with the shape frozen in the boundary integrals,

    P = R [ ∂u∞/∂x − (1/μ) (S_C − S_B A_B⁻¹ S_C|_B) ∂q/∂x ] E,   projected by the frame, bordered by
                                                                  the two constraint terms,

with ∂q/∂x the membrane-load stiffness by coloured forward differences (any law, bending included: it
only evaluates the load), S_C the capsule's dense single-layer matrix on the representative nodes,
S_B A_B⁻¹ S_C|_B the wall's answer through the cached wall factorisation, and E, R the mirror expansion
and restriction. Only the shape derivative of the boundary integrals is left out. Measured at a/ℓ 1.0,
Ca 0.01 (2562 nodes, 0.1ℓ wall): P v is within 0.14 % of J v in a random direction and 0.21 % in a
smooth one (4.1 % and 12 % without the wall term), and one Newton step takes 5 GMRES iterations (15
without it). It costs about 7 s to build there (one thread; some 80 evaluations' worth: the wall's
answer is a solve with the r right-hand sides), so it is reused over the Newton steps and rebuilt only
when a step needs more than ``refresh_iterations``, or the line search fails with a stale one.

**When Newton gives up** — no decrease along the step, a step contracting ‖G‖ by less than
``contraction`` after ``patience`` full steps (Newton converges linearly where J is nearly singular:
near Ca_max, where the steady branch folds), GMRES not converging in ``max_krylov`` iterations on a
fresh preconditioner, a non-finite velocity, a crossed wall — the run is time-stepped on from where the
transient handed over, with the full stop criteria (the remaining time), and its reason says so: a
failure costs the Newton evaluations and nothing else. Continuing from Newton's last iterate instead
was tried and rejected: its steps, limited as they are, can carry a nearly singular case into another
basin (NH a/ℓ 1.0, Ca 0.01: L −0.026ℓ, L_p +0.031ℓ against the chart).

**What it does not do.** It finds a zero of G near the start, stable or not: continuation from a stable
neighbour keeps it on the stable branch, and the time steps decide where there is no steady state
(they take over when Newton fails). The steady state's time is where the transient handed over (0 for
a continued case that started below ``switch_speed``): Newton iterations are not time.

**Measured: not the default** (docs/benchmarks.md, "Steady states by Newton–Krylov"). Where the membrane
is in tension and the start is settled it takes 2–3× fewer evaluations than RKC2 (NH square a/ℓ 1.0,
Ca 0.05 continued: 103 against 338). In the paper's chart the bending-free membrane is in compression
over much of the grid (small Ca, a/ℓ ≥ 1), its element-scale wrinkles have no smooth equilibrium, and
Newton gave up on each of the first 14 cases of a chart build (+12 % evaluations): charts are built by
time steps (``ChartSpec.steady = "time"``), and this solver is there to be improved upon.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.linalg import LinearOperator, gmres

from capsulekit._typing import Array
from capsulekit.bem.mirror import MIRRORS, MirrorSymmetry
from capsulekit.bem.operators import single_layer_matrix
from capsulekit.dynamics import (
    History,
    RunResult,
    StopCriteria,
    Velocity,
    Verdict,
    accept_step,
    failure_verdict,
    finish_run,
)
from capsulekit.errors import ConvergenceError
from capsulekit.flow import CapsuleFlow
from capsulekit.geometry.mesh import SurfaceMesh
from capsulekit.rkc import RKC2

STIFFNESS_STEP = 1e-6
"""Forward-difference step [ℓ] of the membrane-load stiffness (the load is smooth in the nodes)."""

SWITCH = "switch-to-newton"
"""The transient's internal verdict: slow enough for Newton (never a run's outcome)."""

KRYLOV_STEP = 1e-7
"""Relative forward-difference step of the Jacobian-vector products (of ‖x‖ over ‖v‖)."""


def _identity_symmetry(n: int) -> MirrorSymmetry:
    """The trivial 'symmetry' of a mesh solved without mirrors: every node its own orbit."""
    perm = np.tile(np.arange(n), (4, 1))
    images = np.zeros((n, 4), dtype=bool)
    images[:, 0] = True
    return MirrorSymmetry(perm, np.arange(n), images, np.ones((n, 3), dtype=bool))


@dataclass(frozen=True, eq=False)
class Reduction:
    """The unknowns of a shape with the mirror symmetries: ``x = expand(ξ)``, ``ξ = restrict(x)``.

    ``expansion`` is the sparse E (3n × r) of :meth:`MirrorSymmetry.expand` (a position is a vector
    field, so it reflects as one), ``rows`` the flat index of each unknown in a node array.
    """

    symmetry: MirrorSymmetry
    triangles: np.ndarray

    @cached_property
    def columns(self) -> np.ndarray:
        """``(r_nodes, 3)``: the unknown's index of each free representative component, −1 if fixed."""
        index = -np.ones(self.symmetry.free.shape, dtype=int)
        index[self.symmetry.free] = np.arange(self.symmetry.size)
        return index

    @cached_property
    def expansion(self) -> sp.csr_matrix:
        sym, reps = self.symmetry, self.symmetry.representatives
        rows, cols, vals = [], [], []
        for g in range(4):
            sel = np.flatnonzero(sym.images[:, g])
            for c in range(3):
                ok = sel[sym.free[sel, c]]
                rows.append(3 * sym.permutations[g, reps[ok]] + c)
                cols.append(self.columns[ok, c])
                vals.append(np.full(len(ok), MIRRORS[g][c]))
        n = 3 * sym.permutations.shape[1]
        return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n, sym.size))

    @cached_property
    def rows(self) -> np.ndarray:
        reps = self.symmetry.representatives
        return (3 * reps[:, None] + np.arange(3)[None, :])[self.symmetry.free]

    def expand(self, xi: Array) -> Array:
        return np.asarray(self.expansion @ xi).reshape(-1, 3)

    def restrict(self, values: Array) -> Array:
        return np.asarray(values).reshape(-1)[self.rows]

    @cached_property
    def support(self) -> sp.csc_matrix:
        """``(n, r_nodes)``: the nodes whose load moves when representative k's orbit moves (the
        one-ring of each image)."""
        tri, sym = self.triangles, self.symmetry
        n = sym.permutations.shape[1]
        pairs = np.repeat(tri, 3, axis=1).ravel(), np.tile(tri, (1, 3)).ravel()
        ring = sp.csr_matrix((np.ones(pairs[0].size), pairs), shape=(n, n))
        images = [(sym.permutations[g, sym.representatives[sym.images[:, g]]], np.flatnonzero(sym.images[:, g]))
                  for g in range(4)]
        orbit = sp.csr_matrix((np.ones(sum(len(a) for a, _ in images)),
                               (np.concatenate([a for a, _ in images]), np.concatenate([b for _, b in images]))),
                              shape=(n, len(sym.representatives)))
        support = (ring @ orbit).tocsc()
        support.data[:] = 1.0
        return support

    @cached_property
    def colours(self) -> np.ndarray:
        """A greedy colouring of the representatives: two of one colour have disjoint supports, so one
        load evaluation differentiates a whole colour (Curtis–Powell–Reid)."""
        conflict = (self.support.T @ self.support).tocsr()
        colour = -np.ones(conflict.shape[0], dtype=int)
        for k in range(conflict.shape[0]):
            taken = colour[conflict.indices[conflict.indptr[k]:conflict.indptr[k + 1]]]
            free = np.setdiff1d(np.arange(taken.max() + 2), taken[taken >= 0])
            colour[k] = free[0]
        return colour


def reduction_of(flow: CapsuleFlow) -> Reduction:
    """The unknowns the flow's dynamics lives in: the mirror-symmetric subspace when the flow is
    mirrored, else every node component."""
    symmetry = flow.symmetry if flow.mirrored and flow.symmetry is not None else None
    return Reduction(symmetry or _identity_symmetry(int(flow.triangles.max()) + 1), flow.triangles)


def volume_gradients(points: Array, triangles: np.ndarray) -> tuple[float, Array, Array]:
    """V, ∂V/∂x and ∂Z/∂x (each ``(n, 3)``) of the enclosed volume V and its first axial moment
    Z = ∫ z dV, exact for flat triangles: V = Σ_T x₀·(x₁ × x₂)/6 over the tetrahedra to the origin,
    Z = Σ_T V_T (z₀ + z₁ + z₂)/4. The centroid's gradient is (∂Z − z_c ∂V)/V."""
    t = points[triangles]
    volumes = np.einsum("mc,mc->m", t[:, 0], np.cross(t[:, 1], t[:, 2])) / 6.0
    z_sum = t[:, :, 2].sum(axis=1)
    dV, dZ = np.zeros_like(points), np.zeros_like(points)
    for k in range(3):
        d = np.cross(t[:, (k + 1) % 3], t[:, (k + 2) % 3]) / 6.0
        np.add.at(dV, triangles[:, k], d)
        np.add.at(dZ, triangles[:, k], d * (z_sum / 4.0)[:, None])
        np.add.at(dZ[:, 2], triangles[:, k], volumes / 4.0)
    return float(volumes.sum()), dV, dZ


def frame_weights(mesh: SurfaceMesh) -> tuple[Array, Array]:
    """(a, b), each ``(n, 3)``, of the frame's two linear maps at a fixed shape
    (:meth:`CapsuleFlow.to_frame`): the volume correction adds (a·u) n̂, the comoving frame subtracts
    (b·u) e_z, b·u being the centroid's axial velocity (:func:`capsulekit.flow.centroid_velocity`)."""
    tri = mesh.triangles
    w = np.zeros_like(mesh.points)
    for k in range(3):
        np.add.at(w, tri[:, k], mesh._area_vectors / 6.0)  # volume_flux(u) = Σ w·u
    a = -w / float(np.sum(w * mesh.vertex_normals))
    z = mesh.points[tri][:, :, 2]
    b = np.zeros_like(mesh.points)
    for k in range(3):
        np.add.at(b, tri[:, k], (mesh.triangle_areas / 12.0)[:, None] * mesh.triangle_normals
                  * (z[:, k] + z.sum(axis=1))[:, None])
    return a, (b - mesh.centroid[2] * w) / mesh.volume


@dataclass(frozen=True, eq=False)
class SteadyEquation:
    """G(ξ) of the module docstring in the reduced unknowns ξ, for one flow and target (V₀, z₀)."""

    flow: CapsuleFlow
    reduction: Reduction
    volume: float
    axial_position: float
    evaluations: list[int] = field(default_factory=lambda: [0])

    def shape(self, xi: Array) -> Array:
        return self.reduction.expand(xi)

    def full(self, xi: Array) -> Array:
        """G at every node, ``(n, 3)``."""
        self.evaluations[0] += 1
        x = self.shape(xi)
        u = self.flow(x)
        mesh = SurfaceMesh(x, self.reduction.triangles)
        u = u + ((self.volume - mesh.volume) / mesh.area) * mesh.vertex_normals
        u[:, 2] += self.axial_position - mesh.centroid[2]
        return u

    def __call__(self, xi: Array) -> Array:
        return self.reduction.restrict(self.full(xi))

    def load_stiffness(self, x: Array) -> sp.csc_matrix:
        """∂q/∂x E (3n × r, sparse): the membrane load's response to each unknown, by one forward
        difference per colour and component."""
        red, q0 = self.reduction, self.flow.load(x)
        rows, cols, vals = [], [], []
        support = red.support
        for colour in range(int(red.colours.max()) + 1):
            for c in range(3):
                ks = np.flatnonzero((red.colours == colour) & red.symmetry.free[:, c])
                if not ks.size:
                    continue
                v = np.zeros(red.symmetry.size)
                v[red.columns[ks, c]] = STIFFNESS_STEP
                dq = ((self.flow.load(x + red.expand(v)) - q0) / STIFFNESS_STEP).reshape(-1)
                for k in ks:
                    nodes = support.indices[support.indptr[k]:support.indptr[k + 1]]
                    r = (3 * nodes[:, None] + np.arange(3)).ravel()
                    rows.append(r)
                    cols.append(np.full(r.size, red.columns[k, c]))
                    vals.append(dq[r])
        return sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(x.size, red.symmetry.size))

    def wall_answer(self, mesh: SurfaceMesh, stiffness: sp.csc_matrix) -> Array:
        """(1/μ) S_B A_B⁻¹ S_C ∂q/∂x E on the free representative components (r × r): the wall's answer
        to the load's response, the shape frozen (:meth:`CapsuleFlow.disturbance`)."""
        wall, red = self.flow.wall, self.reduction
        assert wall is not None
        on_wall = single_layer_matrix(mesh, wall.targets)  # (3 n_w, 3n)
        rhs = np.asarray((stiffness.T @ on_wall.T).T)  # (3 n_w, r)
        back = single_layer_matrix(wall.mesh, mesh.points[red.symmetry.representatives])  # (3 n_r, 3 N_B)
        if wall.symmetry is not None:
            rhs = rhs[wall.symmetry.free.reshape(-1)]
            back = wall.symmetry.reduce_columns(back)
        density = sla.lu_solve((wall.lu, wall.piv), rhs, check_finite=False)
        return (back[red.symmetry.free.reshape(-1)] @ density) / self.flow.viscosity

    def preconditioner(self, xi: Array) -> Array:
        """The dense r × r matrix P of the module docstring at ξ."""
        red, flow = self.reduction, self.flow
        x = self.shape(xi)
        mesh = SurfaceMesh(x, red.triangles)
        reps = red.symmetry.representatives
        free = red.symmetry.free.reshape(-1)
        stiffness = self.load_stiffness(x)
        capsule = single_layer_matrix(mesh, x[reps], viscosity=flow.viscosity)[free]  # (r, 3n)
        P = -np.asarray((stiffness.T @ capsule.T).T)
        if flow.wall is not None:
            P += self.wall_answer(mesh, stiffness)
        velocity = flow.undisturbed.undisturbed_velocity
        base = velocity(x[reps])
        for d in range(3):  # ∂u∞/∂x, node by node
            step = np.zeros(3)
            step[d] = STIFFNESS_STEP
            gradient = (velocity(x[reps] + step) - base) / STIFFNESS_STEP
            ok = red.symmetry.free[:, d]
            for c in range(3):
                both = np.flatnonzero(ok & red.symmetry.free[:, c])
                P[red.columns[both, c], red.columns[both, d]] += gradient[both, c]
        E = red.expansion
        normals, axis = red.restrict(mesh.vertex_normals), red.restrict(np.tile([0.0, 0.0, 1.0], (len(x), 1)))
        a, b = frame_weights(mesh)
        if flow.volume_correction:
            P += np.outer(normals, (E.T @ a.reshape(-1)) @ P)
        P -= np.outer(axis, (E.T @ b.reshape(-1)) @ P)
        volume, dV, dZ = volume_gradients(x, red.triangles)
        P -= np.outer(normals / mesh.area, E.T @ dV.reshape(-1))
        P -= np.outer(axis, E.T @ ((dZ - mesh.centroid[2] * dV) / volume).reshape(-1))
        return P


def supported(flow: Velocity) -> str | None:
    """Why ``flow`` cannot be solved for a steady state here (None: it can): a centred capsule in a
    channel at viscosity ratio 1, no gravity, not held off-centre."""
    if not isinstance(flow, CapsuleFlow):
        return "the velocity is not a capsule flow"
    if flow.wall is None or not flow.comoving:
        return "unbounded flow (the membrane tank-treads at steady state)"
    if flow.held or any(flow.body_force):
        return "an off-centre or settling capsule"
    if flow.viscosity_ratio != 1.0:
        return "a viscosity ratio other than 1"
    return None


@dataclass(frozen=True)
class NewtonKrylov:
    """Steady state by Newton–Krylov (module docstring), time-stepped by ``fallback`` when it fails.

    Parameters
    ----------
    tolerance
        Converged when the largest node speed of G is below this [V].
    switch_speed
        Newton starts once the largest node speed is below this [V]: a start further from its steady
        state (a sphere at rest) is time-stepped by ``fallback`` until then, the transient that explicit
        steps follow well, and Newton takes the slow tail that they do not.
    max_displacement
        Largest node move of one Newton step [ℓ] (a longer step is shortened along its direction).
    max_newton
        Newton steps before giving up.
    patience, contraction
        After ``patience`` full Newton steps (neither shortened to ``max_displacement`` nor cut by
        the line search), give up when one lowers ‖G‖₂ by less than the factor ``contraction``: Newton
        converges linearly where J is nearly singular (near Ca_max, where the steady branch folds) and
        the time steps are then as fast.
    gmres_tolerance
        GMRES's relative residual per Newton step.
    max_krylov
        Krylov iterations per Newton step; a freshly preconditioned step that does not converge in
        them gives up (the preconditioner does not capture J: e.g. a compressed, wrinkling membrane).
    refresh_iterations
        Rebuild the preconditioner after a step that needed more iterations than this.
    min_step
        The line search's smallest step fraction before the step is called a failure.
    fallback
        The time integrator for the cases Newton cannot solve (and for flows it does not support:
        :func:`supported`).
    """

    tolerance: float = 1e-5
    switch_speed: float = 0.2
    max_displacement: float = 0.1
    max_newton: int = 15
    patience: int = 2
    contraction: float = 0.5
    gmres_tolerance: float = 1e-3
    max_krylov: int = 60
    refresh_iterations: int = 40
    min_step: float = 1.0 / 16.0
    fallback: RKC2 = field(default_factory=RKC2)

    def run(self, velocity, mesh: SurfaceMesh, criteria: StopCriteria, *, progress=None) -> RunResult:
        if supported(velocity) is not None:
            return self.fallback.run(velocity, mesh, criteria, progress=progress)
        start = time.perf_counter()
        history = History()
        x, u, t, steps, evals, verdict = self._transient(velocity, mesh, criteria, history, progress)
        if verdict is not None:  # the time steps ended the run: steady, no steady state, a failure
            return finish_run(x, verdict, t, steps, evals, history, start)
        current = mesh.with_points(x)
        equation = SteadyEquation(velocity, reduction_of(velocity), current.volume, float(current.centroid[2]))
        best = [equation.reduction.restrict(x)]
        try:
            xi, newton, speed = self._solve(equation, current, u, history, progress, t, best)
        except KeyboardInterrupt as err:
            return finish_run(equation.shape(best[0]), failure_verdict(err), t, steps,
                              evals + equation.evaluations[0], history, start)
        except (ConvergenceError, FloatingPointError, np.linalg.LinAlgError) as err:
            spent = evals + equation.evaluations[0]
            rest = replace(criteria, max_time=max(criteria.max_time - t, criteria.area_window),
                           min_time=max(criteria.min_time - t, 0.0))
            run = self.fallback.run(velocity, current, rest, progress=progress)
            return replace(run, reason=(f"Newton–Krylov did not converge at t = {t:.3g} ({err}; {spent} evaluations "
                                        f"so far); time-stepped on from there: {run.reason}"),
                           time=t + run.time, velocity_evaluations=run.velocity_evaluations + spent,
                           wall_time_s=time.perf_counter() - start)
        evals += equation.evaluations[0]
        reason = (f"steady: Newton–Krylov, largest node speed {speed:.2e} after {newton} Newton steps"
                  + (f" from t = {t:.3g}" if t > 0 else "") + f" ({evals} velocity evaluations)")
        return finish_run(equation.shape(xi), Verdict(True, reason, "steady"), t, steps + newton, evals, history,
                          start)

    def _transient(self, velocity, mesh: SurfaceMesh, criteria: StopCriteria, history: History, progress):
        """Time steps (``fallback``'s integrator) until the largest node speed is below ``switch_speed``:
        (x, u, t, steps, evaluations, None), or the run's own end (x, u, t, steps, evaluations, verdict);
        u is the velocity at x, G there (its restoring terms vanish at the state they are taken from)."""
        last = [velocity(mesh.points)]
        history.append(0.0, mesh, last[0], 0.0)
        if float(np.linalg.norm(last[0], axis=1).max()) < self.switch_speed:
            return mesh.points.copy(), last[0], 0.0, 0, 1, None

        def accept(x: Array, u: Array, t: float, dt: float) -> Verdict | None:
            last[0] = u
            verdict = accept_step(history, mesh, x, u, t, dt, criteria, progress)
            if verdict is None and history.max_speed[-1] < self.switch_speed:
                return Verdict(False, "switch", SWITCH)
            return verdict

        x, verdict, t, steps, evals = self.fallback.integrate(
            velocity, mesh.points.copy(), h=float(mesh.edge_lengths.mean()), max_time=criteria.max_time,
            accept=accept)
        return x, last[0], t, steps, evals + 1, None if verdict.outcome == SWITCH else verdict

    def _solve(self, equation: SteadyEquation, mesh: SurfaceMesh, f_full: Array, history: History, progress,
               t: float, best: list) -> tuple[Array, int, float]:
        """(ξ, Newton steps, largest speed) at convergence; raises ConvergenceError otherwise, with the
        last accepted iterate in ``best[0]`` (what an interrupted run returns)."""
        xi = equation.reduction.restrict(mesh.points)
        f = equation.reduction.restrict(f_full)
        lu, fresh, norms, full_steps = None, False, [float(np.linalg.norm(f))], 0
        for step in range(self.max_newton + 1):
            speed = float(np.linalg.norm(f_full, axis=1).max())
            if not np.isfinite(speed):
                raise ConvergenceError("non-finite velocity")
            if speed < self.tolerance:
                return xi, step, speed
            if step == self.max_newton:
                break
            if full_steps > self.patience and norms[-1] > self.contraction * norms[-2]:
                raise ConvergenceError(f"slow contraction at Newton step {step} (‖G‖ {norms[-2]:.2e} → "
                                       f"{norms[-1]:.2e}; largest speed {speed:.2e})")
            if lu is None:
                lu, fresh = sla.lu_factor(equation.preconditioner(xi), check_finite=False), True
            dx, iterations, solved = self._newton_step(equation, xi, f, lu)
            if iterations >= self.max_krylov and fresh:
                raise ConvergenceError(f"GMRES did not converge in {self.max_krylov} iterations at Newton step "
                                       f"{step + 1}")
            largest = float(np.abs(dx).max())
            if largest > self.max_displacement:
                dx *= self.max_displacement / largest
            trial, f_trial, f_full_trial, lam = self._line_search(equation, xi, f, dx)
            if trial is None:
                if fresh:
                    raise ConvergenceError(f"no decrease of the residual at Newton step {step + 1}")
                lu = None  # a stale preconditioner: rebuild it here and retry
                continue
            xi, f, f_full = trial, f_trial, f_full_trial
            full_steps += largest <= self.max_displacement and lam == 1.0
            best[0] = xi
            norms.append(float(np.linalg.norm(f)))
            current = mesh.with_points(equation.shape(xi))
            history.append(t, current, f_full, 0.0)
            if progress is not None:
                progress(t, current)
            fresh = False
            if iterations > self.refresh_iterations or not solved:
                lu = None
        raise ConvergenceError(f"not converged in {self.max_newton} Newton steps (largest speed {speed:.2e})")

    def _newton_step(self, equation: SteadyEquation, xi: Array, f: Array, lu) -> tuple[Array, int, bool]:
        """δξ with ‖J P⁻¹ y + G‖ ≤ gmres_tolerance ‖G‖, δξ = P⁻¹ y, the Krylov iterations used and
        whether GMRES reached its tolerance. (Its recursive residual may reach it while the explicit one,
        recomputed with one more forward difference, misses it by that difference's error: the step is
        then still taken, the line search judges it.)"""
        scale = float(np.linalg.norm(xi))

        def product(y: Array) -> Array:
            v = sla.lu_solve(lu, y, check_finite=False)
            norm = float(np.linalg.norm(v))
            if norm == 0.0:
                return np.zeros_like(v)
            h = KRYLOV_STEP * max(scale, 1.0) / norm
            return (equation(xi + h * v) - f) / h

        operator = LinearOperator((f.size, f.size), matvec=product, dtype=float)
        count = [0]
        atol = 0.1 * self.tolerance
        y, info = gmres(operator, -f, rtol=self.gmres_tolerance, atol=atol, restart=self.max_krylov, maxiter=1,
                        callback=lambda _: count.__setitem__(0, count[0] + 1), callback_type="pr_norm")
        return sla.lu_solve(lu, y, check_finite=False), count[0], info == 0

    def _line_search(self, equation: SteadyEquation, xi: Array, f: Array, dx: Array):
        """The first of ξ + λδξ, λ = 1, 1/2, ... ≥ min_step, that lowers ‖G‖₂ (Armijo): (ξ, G reduced,
        G at every node, λ), or Nones and 0."""
        norm, lam = float(np.linalg.norm(f)), 1.0
        while lam >= self.min_step:
            trial = xi + lam * dx
            f_full = equation.full(trial)
            f_trial = equation.reduction.restrict(f_full)
            if np.all(np.isfinite(f_trial)) and np.linalg.norm(f_trial) <= (1.0 - 1e-4 * lam) * norm:
                return trial, f_trial, f_full, lam
            lam /= 2.0
        return None, None, None, 0.0
