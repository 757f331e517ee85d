"""The whole-body QP (eqs. 8-11) held to computations that do not use proxsuite: every solution against a KKT
certificate found by an active-set iteration written here, every relaxation against a feasibility LP (scipy's
HiGHS) and the relaxed problem's own KKT certificate, and the joint-limit barrier rows against their formula
(docs/control.md, "Inequalities")."""
import general_robotics_toolbox as rox
import numpy as np
import pytest
from scipy.optimize import linprog

from bow_cloth_control.controller import WholeBodyController
from bow_cloth_control.task_controller import TaskCommand, TaskGains
from bow_cloth_control.task_frame import TaskFrame, task_frame
from bow_cloth_control.wholebody_qp import N_INEQUALITY, N_U, QpError, QpProblem, QpSolver, QpWeights, build_qp
from bow_sim_bridge.fake_bow_node import CARRY_ARMS

CERTIFICATE = 1e-9  # KKT certificate: constraint violation, stationarity residual and wrong-signed multipliers
MATCH = 1e-6  # proxsuite's command against the certified optimum (docs/control.md: <= 1e-6)
ACCEPTED = 1e-6  # the adapter uses a solution violating its rows by less than this
INFEASIBLE = 1e-5  # least violation above this: infeasible by a margin far above HiGHS's 1e-7 tolerance
FEASIBLE = 1e-7  # least violation below this: feasible (HiGHS's own feasibility tolerance)
RELAXED_WEIGHT = 1e3  # docs/control.md: the orientation becomes a cost of weight 10^3 when infeasible
NO_BOUND = 1e19  # at or beyond this a bound is proxsuite's "none" (1e20)
CARRY = np.array(CARRY_ARMS)


# --- independent certificates --------------------------------------------------------------------------------

def _kkt_optimum(H, g, A, b, C, lo, up, x_start, max_iter=100):
    """argmin 1/2 x^T H x + g^T x  s.t.  A x = b, lo <= C x <= up  (H positive definite: unique), with its
    certificate. An active-set iteration started from the rows active at ``x_start`` (16,): solve the KKT system
    with the working rows as equalities, drop the worst wrong-signed multiplier or add the most violated row, until
    x is feasible and every multiplier has its sign (H x + g + A^T y + C_w^T z = 0; z <= 0 on a lower bound, >= 0
    on an upper). Such an x is the optimum whatever the start: the start only saves iterations.
    Returns x (16,) or None if no certificate within ``max_iter``."""
    n = len(g)
    Cx0 = C @ x_start
    working = {i: -1 for i in np.flatnonzero(Cx0 - lo <= 1e-7)}  # row -> bound (-1 lower, +1 upper)
    working.update({i: 1 for i in np.flatnonzero(up - Cx0 <= 1e-7)})
    for _ in range(max_iter):
        rows = sorted(working)
        side = np.array([working[i] for i in rows], dtype=int)
        M = np.vstack([A, C[rows]])
        m = M.shape[0]
        K = np.block([[H, M.T], [M, np.zeros((m, m))]])
        rhs = np.concatenate([-g, b, np.where(side < 0, lo[rows], up[rows])])
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]  # dependent working rows: x is still unique
        x, z = sol[:n], sol[n + len(b):]
        Cx = C @ x
        over = np.maximum(lo - Cx, Cx - up)
        wrong = side * -z if rows else np.zeros(0)  # > 0: a multiplier of the wrong sign
        residual = H @ x + g + M.T @ sol[n:]
        if (np.max(over, initial=0.0) <= CERTIFICATE and np.max(wrong, initial=0.0) <= CERTIFICATE
                and np.max(np.abs(A @ x - b), initial=0.0) <= CERTIFICATE
                and np.max(np.abs(residual)) <= CERTIFICATE):
            return x
        if np.max(wrong, initial=0.0) > np.max(over, initial=0.0):
            del working[rows[int(np.argmax(wrong))]]
        else:
            i = int(np.argmax(over))
            working[i] = -1 if lo[i] - Cx[i] > Cx[i] - up[i] else 1
    return None


def _least_violation(p: QpProblem, with_equality: bool = True) -> float:
    """min over u of the largest violation of p's rows (A u = b if asked, l <= C u <= u) [the rows' units]: an
    LP in (u, t), min t s.t. |A u - b| <= t, C u <= u_up + t, C u >= l - t; 0 when the rows are feasible."""
    blocks, rhs = [], []
    A, b = (p.A, p.b) if with_equality else (np.zeros((0, N_U)), np.zeros(0))
    upper, lower = p.u < NO_BOUND, p.l > -NO_BOUND
    for M, v in ((A, b), (-A, -b), (p.C[upper], p.u[upper]), (-p.C[lower], -p.l[lower])):
        blocks.append(np.hstack([M, -np.ones((len(v), 1))]))
        rhs.append(v)
    cost = np.zeros(N_U + 1)
    cost[-1] = 1.0
    lp = linprog(cost, A_ub=np.vstack(blocks), b_ub=np.concatenate(rhs), bounds=[(None, None)] * N_U + [(0, None)],
                 method="highs")
    assert lp.status == 0, lp.message
    return float(lp.fun)


def _relaxed(p: QpProblem):
    """The relaxed problem docs/control.md states: the same cost plus 10^3 |J_E u - omega_E^d|^2, no equality.
    In proxsuite's form (1/2 u^T H u + g^T u is half the documented cost) that adds w A^T A to H, -w A^T b to g."""
    return p.H + RELAXED_WEIGHT * p.A.T @ p.A, p.g - RELAXED_WEIGHT * p.A.T @ p.b


def _certify(p: QpProblem, solver: QpSolver) -> tuple[str, float, np.ndarray | None]:
    """Solve ``p`` through the adapter and certify its answer, whatever it is: (the case's class, the distance
    [rad/s, m/s] of the command from the certified optimum, the command (16,) or None). Fails the test on any
    answer it cannot certify."""
    least = _least_violation(p)
    try:
        result = solver.solve(p)
    except QpError:  # allowed only if even the relaxed problem has no feasible point
        assert _least_violation(p, with_equality=False) > INFEASIBLE, "QpError although the limits are feasible"
        return "failed", 0.0, None
    Cu = p.C @ result.u
    assert np.all(Cu >= p.l - ACCEPTED) and np.all(Cu <= p.u + ACCEPTED), "a limit row is violated"
    if result.status == "solved":
        np.testing.assert_allclose(p.A @ result.u, p.b, atol=ACCEPTED)
        x = _kkt_optimum(p.H, p.g, p.A, p.b, p.C, p.l, p.u, result.u)
        assert x is not None, "no KKT certificate for a solved problem"
        return "solved", float(np.max(np.abs(x - result.u))), result.u
    assert result.status == "relaxed", result.status
    assert least > INFEASIBLE, f"relaxed although the orientation equality is feasible (least violation {least:.1e})"
    H, g = _relaxed(p)
    x = _kkt_optimum(H, g, np.zeros((0, N_U)), np.zeros(0), p.C, p.l, p.u, result.u)
    assert x is not None, "no KKT certificate for the relaxed problem"
    return "relaxed", float(np.max(np.abs(x - result.u))), result.u


# --- the cases -----------------------------------------------------------------------------------------------

def _unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _random_state(c: WholeBodyController, rng):
    """(q, base, desired frame, grippers, task command) of a random state around the carry pose (some joints at
    their limits), the controller captured there, with a desired frame a little off the current one."""
    q = np.clip(CARRY + rng.normal(scale=0.5, size=14), c.kin.lower, c.kin.upper)
    base = (rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-3, 3))
    c.capture(q, base)
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, base)
    f = task_frame(p_l, p_r)
    desired = TaskFrame(f.p + rng.normal(scale=0.1, size=3),
                        rox.R2q(rox.rot(_unit(rng), rng.normal(scale=0.2)) @ f.R), f.w + rng.normal(scale=0.05))
    return (q, base, desired, *c.tick_task(q, base, desired))


def _problems(c: WholeBodyController, rng, n: int):
    """``n`` QPs around the carry pose, where the robot works (some joints at their limits), each with a desired
    frame a little off the current one, with and without the line-of-sight rows."""
    for _ in range(n):
        q, base, desired, grippers, cmd = _random_state(c, rng)
        hands = np.array(desired.hands()) + desired.R[:, 0] * rng.uniform(0.3, 0.8)  # the person, ahead
        sight = c.sight(q, base, hands) if rng.random() < 0.5 else None
        yield build_qp(grippers, q, c.q_nominal, c.T_odom_torso(base), cmd, c.limits, c.weights, sight)


def _summary(cases) -> dict:
    """Counts and worst distances per class of :func:`_certify`'s answers; fails if any distance exceeds MATCH."""
    counts = {k: sum(1 for cls, _, _ in cases if cls == k) for k in ("solved", "relaxed", "failed")}
    worst = {k: max([e for cls, e, _ in cases if cls == k], default=0.0) for k in counts}
    print(f"{counts}, worst distance from the certified optimum {worst}")
    for k, e in worst.items():
        assert e <= MATCH, f"{k}: {e:.1e} from the certified optimum"
    return counts


def test_every_qp_solution_is_certified_over_random_states():
    """300 states around the carry pose, each the first tick of a fresh solver: every one certified, none
    skipped (a persistent solver across unrelated states: the test below)."""
    c = WholeBodyController()
    c.capture(CARRY, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(11)
    counts = _summary([_certify(p, QpSolver(6, N_INEQUALITY)) for p in _problems(c, rng, 300)])
    assert sum(counts.values()) == 300
    assert counts["solved"] >= 290  # these demands are feasible nearly always: relaxations are the exception


def _unreachable_turns(rng, n: int):
    """QPs whose gripper turn (eq. 7 at K_E = 60 /s) often exceeds what the joint and base limits allow."""
    c = WholeBodyController(gains=TaskGains(keep_orientation=60.0))
    c.capture(CARRY, (0.0, 0.0, 0.0))
    return list(_problems(c, rng, n))


def test_relaxed_fallback_is_the_optimum_of_the_relaxed_problem():
    """Demands beyond the limits, each through a fresh solver: an infeasible orientation equality (by the LP) is
    relaxed, and the relaxed command is that problem's certified optimum; a feasible one is solved exactly."""
    cases = [_certify(p, QpSolver(6, N_INEQUALITY)) for p in _unreachable_turns(np.random.default_rng(5), 150)]
    counts = _summary(cases)
    assert counts["relaxed"] >= 40 and counts["solved"] >= 40, counts  # both classes well represented
    assert counts["failed"] == 0  # the limits alone are always feasible here


def test_closed_loop_ticks_are_certified():
    """Every tick of two closed loops on the kinematic model through the controller's persistent, warm-started
    solver: pressed against a joint limit with the orientation held, and a sideways reach."""
    from bow_sim_bridge.unicycle import Pose2D, integrate

    cases = []
    for offset, widen, seconds in (([0.0, 0.0, 0.8], 0.8, 3.0), ([0.0, 0.15, 0.0], 0.0, 2.0)):
        c = WholeBodyController()
        q, base = CARRY.copy(), Pose2D()
        c.capture(q, (0.0, 0.0, 0.0))
        (_, p_l, _), (_, p_r, _) = c.kin.grippers(q, (0.0, 0.0, 0.0))
        f = task_frame(p_l, p_r)
        target = TaskFrame(f.p + offset, rox.R2q(rox.rot([1.0, 0.0, 0.0], 0.3) @ f.R), f.w + widen)
        for _ in range(int(seconds / 0.01)):
            pose = (base.x, base.y, base.theta)
            grippers, cmd = c.tick_task(q, pose, target)
            p = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(pose), cmd, c.limits, c.weights)
            cases.append(_certify(p, c.solver))
            u = cases[-1][2] if cases[-1][2] is not None else np.zeros(N_U)  # a failed tick commands zero
            q, base = q + 0.01 * u[:14], integrate(base, u[14], u[15], 0.01)
    assert sum(_summary(cases).values()) == 500


def test_one_solver_across_unrelated_states_is_certified():
    """The states of the two tests above through one persistent solver: a case's answer must not depend on the
    problems solved before it (warm-started, proxsuite's did)."""
    c = WholeBodyController()
    c.capture(CARRY, (0.0, 0.0, 0.0))
    problems = list(_problems(c, np.random.default_rng(11), 300)) + _unreachable_turns(np.random.default_rng(5), 150)
    _summary([_certify(p, c.solver) for p in problems])


# --- the joint-limit barrier rows ----------------------------------------------------------------------------

GAMMA = 5.0  # [1/s] barrier gain, docs/control.md
MARGIN = 0.05  # [rad] kept from every limit
BASE_V, BASE_OMEGA = 1.0, 1.0  # [m/s], [rad/s]


def _near_limits(rng, lower, upper):
    """Joint states (14,) that visit every regime of the barrier: deep inside (rows at the velocity limit), within
    a few tenths of a limit (the barrier's linear part), inside the margin and beyond the limit."""
    pick = rng.integers(0, 3, size=14)
    at_lower = lower + MARGIN + rng.normal(scale=0.2, size=14)
    at_upper = upper - MARGIN + rng.normal(scale=0.2, size=14)
    return np.where(pick == 0, rng.uniform(lower, upper), np.where(pick == 1, at_lower, at_upper))


def test_joint_limit_barrier_rows_follow_their_formula():
    """Rows 0-15 of C are the identity on u; joint i's bounds are
    -gamma (q_i - q_min,i - m) <= u_i <= gamma (q_max,i - m - q_i), each clipped to +-the URDF velocity limit;
    the base's are +-1 m/s and +-1 rad/s. Row by row, for random joint states."""
    c = WholeBodyController()
    lower, upper, vmax = c.kin.lower, c.kin.upper, c.kin.velocity  # the URDF's
    zero = TaskCommand(*(np.zeros(3) for _ in range(4)), np.zeros(7), 0.0, 0.0, 0.0)
    rng = np.random.default_rng(17)
    regimes = {"velocity limit": 0, "barrier": 0, "pushed back in": 0}
    for _ in range(200):
        q = _near_limits(rng, lower, upper)
        base = tuple(rng.uniform(-2.0, 2.0, 3))
        q_nominal = np.clip(q + rng.normal(scale=0.3, size=14), lower, upper)  # the rows follow q, not the posture
        p = build_qp(c.kin.grippers(q, base), q, q_nominal, c.T_odom_torso(base), zero, c.limits, c.weights)
        np.testing.assert_array_equal(p.C[:N_U], np.eye(N_U))
        lo = np.clip(-GAMMA * (q - lower - MARGIN), -vmax, vmax)
        hi = np.clip(GAMMA * (upper - MARGIN - q), -vmax, vmax)
        assert np.all(lo <= hi)  # the URDF's ranges exceed 2 m: the two bounds never cross
        for i in range(14):
            assert p.l[i] == pytest.approx(lo[i], abs=1e-12), f"joint {i} lower bound at q = {q[i]}"
            assert p.u[i] == pytest.approx(hi[i], abs=1e-12), f"joint {i} upper bound at q = {q[i]}"
        np.testing.assert_array_equal(p.l[14:16], [-BASE_V, -BASE_OMEGA])
        np.testing.assert_array_equal(p.u[14:16], [BASE_V, BASE_OMEGA])
        saturated = (np.abs(lo) == vmax) & (np.abs(hi) == vmax)
        regimes["velocity limit"] += int(np.sum(saturated))
        regimes["barrier"] += int(np.sum(~saturated))
        regimes["pushed back in"] += int(np.sum((lo > 0) | (hi < 0)))
    print(regimes)
    assert min(regimes.values()) >= 200  # every regime visited many times


# the paper's profile (config/paper/wholebody_qp.yaml): eq. 10 with lambda_1, lambda_2 only, no posture target
PAPER_WEIGHTS = QpWeights(internal=1.0, base=0.1, arm_effort=0.0, posture_gain=0.0)


def test_eq9_null_space_form_gives_the_same_command_as_the_equality_form():
    """Eq. 9 as written: u = J_E^+ v_E + J_E^perp xi, eq. 10 minimised over xi under eq. 11's rows, solved by the
    active-set iteration above. The QP's cost is eq. 10 with the paper's weights (built here from the Jacobians,
    J_TEC^perp by an SVD: the same to the null projector's 1e-10 damping), and where J_E has full row rank eq. 9
    spans the same affine set, so its optimum must be the QP's (orientation as an equality)."""
    from scipy.linalg import null_space

    rng = np.random.default_rng(9)
    c = WholeBodyController(weights=PAPER_WEIGHTS)
    base_rows = np.zeros((2, N_U))
    base_rows[0, 14] = base_rows[1, 15] = 1.0
    compared = with_active_limits = 0
    for _ in range(60):
        q, base, _, grippers, cmd = _random_state(c, rng)
        p = build_qp(grippers, q, c.q_nominal, c.T_odom_torso(base), cmd, c.limits, PAPER_WEIGHTS)
        try:
            ours = c.solver.solve(p)
        except QpError:
            continue
        (_, _, J_l), (_, _, J_r) = grippers
        J_E, J_T = np.vstack([J_l[:3], J_r[:3]]), np.vstack([J_l[3:], J_r[3:]])
        if ours.status != "solved" or np.linalg.matrix_rank(J_E) < 6:
            continue
        v_E = np.concatenate([cmd.omega_left, cmd.omega_right])
        v_T = np.concatenate([cmd.v_left, cmd.v_right])
        u0, N_E = np.linalg.pinv(J_E) @ v_E, null_space(J_E)  # eq. 9
        N = null_space(np.vstack([J_T, J_E, base_rows]))  # J_TEC^perp
        w = PAPER_WEIGHTS
        H = J_T.T @ J_T + w.internal * N @ N.T + w.base * base_rows.T @ base_rows + w.damping * np.eye(N_U)
        np.testing.assert_allclose(p.H, H, atol=1e-8)
        np.testing.assert_allclose(p.g, -J_T.T @ v_T, atol=1e-12)
        H, g = p.H, p.g  # the damping's 3e-9 in H moves this ill-conditioned optimum by up to ~4e-6
        xi = _kkt_optimum(N_E.T @ H @ N_E, N_E.T @ (H @ u0 + g), np.zeros((0, N_E.shape[1])), np.zeros(0),
                          p.C @ N_E, p.l - p.C @ u0, p.u - p.C @ u0, N_E.T @ (ours.u - u0))
        assert xi is not None, "no KKT certificate for eq. 9's problem"
        np.testing.assert_allclose(u0 + N_E @ xi, ours.u, atol=MATCH)
        compared += 1
        Cu = p.C @ ours.u
        with_active_limits += bool(np.any((Cu - p.l < 1e-7) | (p.u - Cu < 1e-7)))
    assert compared >= 30 and with_active_limits >= 10, (compared, with_active_limits)


def test_eq7_as_a_cost_is_the_certified_optimum_and_tends_to_the_equality():
    """weight_gripper_orientation > 0: no equality rows, H and g holding w |J_E u - omega_E^d|^2. The solutions
    (w 0.01, 1) against the KKT certificate of that cost written here from the equality problem's rows; as w grows the
    command tends to the equality's wherever that is feasible, and a small w leaves the grippers' angular
    velocity off its demand, at a gain in the linear task."""
    hard = WholeBodyController()
    hard.capture(CARRY, (0.0, 0.0, 0.0))
    rng = np.random.default_rng(23)
    gaps, misses, compared = {1.0: [], 1e4: []}, [], 0
    for _ in range(40):
        q, base, desired, grippers, cmd = _random_state(hard, rng)
        p0 = build_qp(grippers, q, hard.q_nominal, hard.T_odom_torso(base), cmd, hard.limits, hard.weights)
        try:
            u_hard = QpSolver(6, N_INEQUALITY).solve(p0)
        except QpError:
            continue
        if u_hard.status != "solved":
            continue
        compared += 1
        for w in (1e-2, 1.0, 1e4):
            weights = QpWeights(gripper_orientation=w)
            p = build_qp(grippers, q, hard.q_nominal, hard.T_odom_torso(base), cmd, hard.limits, weights)
            assert p.A.shape == (0, N_U) and p.b.shape == (0,)
            u = QpSolver(0, N_INEQUALITY).solve(p).u
            x = _kkt_optimum(p0.H + w * p0.A.T @ p0.A, p0.g - w * p0.A.T @ p0.b, np.zeros((0, N_U)), np.zeros(0),
                             p0.C, p0.l, p0.u, u)
            if w < 1e2:  # at 1e4 the conditioning puts proxsuite's answer beyond MATCH: the trend only
                # 10 x MATCH: without the 6 equality rows more directions are held only by the damping eps
                assert x is not None and np.max(np.abs(u - x)) <= 10 * MATCH
            if w in gaps:
                gaps[w].append(float(np.max(np.abs(u - u_hard.u))))
            else:
                misses.append(float(np.linalg.norm(p0.A @ u - p0.b)))
    assert compared >= 30
    assert max(gaps[1e4]) < 1e-3 and np.median(gaps[1e4]) < 0.1 * np.median(gaps[1.0])
    assert np.median(misses) > 1e-3  # a small weight does give way on the orientation


def test_the_controller_solves_eq7_as_a_cost_without_equality_rows():
    c = WholeBodyController(weights=QpWeights(gripper_orientation=0.01))
    assert c.solver.n_eq == 0
    c.capture(CARRY, (0.0, 0.0, 0.0))
    (_, p_l, _), (_, p_r, _) = c.kin.grippers(CARRY, (0.0, 0.0, 0.0))
    f = task_frame(p_l, p_r)
    tick = c.tick(CARRY, (0.0, 0.0, 0.0), TaskFrame(f.p + [0.05, 0.0, 0.0], f.quat_wxyz, f.w))
    assert tick.result.status == "solved" and len(tick.result.y) == 0  # no equality rows, no multipliers
    assert tick.result.u[14] > 0  # the base moves towards a frame straight ahead
