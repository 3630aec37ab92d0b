"""The baseline a user would write: numpy right-hand side + ``solve_ivp``.

The paper's controllers -- (a) inverse dynamics with integral action, eq.
2-3, (b) Lyapunov, (c) discontinuous -- and a user's law (PID plus gravity
compensation) on the Table I arm, tracking eq. 22, written with plain
``np.array`` operations and deliberately independent of the manipctl
package, so the benchmark compares the package against code a student would
write.
"""

import numpy as np
from scipy.integrate import solve_ivp

# Table I
M1 = M2 = 1.0
I1 = I2 = 0.25
L1 = 0.5
LC1 = LC2 = 0.25
G0 = 9.81


def arm_terms(q, dq):
    """Return ``D(q)``, ``C(q, dq)`` and ``G(q)`` of eq. 1 as numpy arrays.

    Parameters
    ----------
    q, dq : ndarray, shape (2,)
        Joint angles (rad) and velocities (rad/s).

    Returns
    -------
    D : ndarray, shape (2, 2)
    C : ndarray, shape (2, 2)
    G : ndarray, shape (2,)
    """
    c2 = np.cos(q[1])
    d11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I1 + I2
    d12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    d22 = M2 * LC2**2 + I2
    D = np.array([[d11, d12], [d12, d22]])
    h = -M2 * L1 * LC2 * np.sin(q[1])
    C = np.array([[h * dq[1], h * (dq[0] + dq[1])], [-h * dq[0], 0.0]])
    G = np.array([(M1 * LC1 + M2 * L1) * G0 * np.cos(q[0])
                  + M2 * LC2 * G0 * np.cos(q[0] + q[1]),
                  M2 * LC2 * G0 * np.cos(q[0] + q[1])])
    return D, C, G


def make_lyapunov_rhs(kd=2.0, ki=1.0, lam=2.0, d=(0.0, 0.0), eps=None):
    """Closed-loop right-hand side of controller (b), or (c) if `eps` is set.

    Parameters
    ----------
    kd, ki, lam : float
        Gains of eq. 23 (`ki` unused for (c)).
    d : sequence of 2 floats
        Constant torque disturbance in N m.
    eps : float, optional
        Boundary layer of the discontinuous law (c), eq. 21; None: law (b).

    Returns
    -------
    callable
        ``rhs(t, x)`` with ``x = (q1, q2, dq1, dq2, dhat1, dhat2)`` for (b)
        and ``(q1, q2, dq1, dq2)`` for (c).
    """
    d = np.asarray(d, dtype=float)

    def rhs(t, x):
        q, dq = x[0:2], x[2:4]
        qd = 0.5 * np.array([np.sin(t), np.cos(t)])
        dqd = 0.5 * np.array([np.cos(t), -np.sin(t)])
        ddqd = -qd
        D, C, G = arm_terms(q, dq)
        e, de = q - qd, dq - dqd
        dxi = dqd - lam * e
        ddxi = ddqd - lam * de
        sigma = de + lam * e
        u = D @ ddxi + C @ dxi + G
        if eps is None:
            dhat = x[4:6]
            u = u - kd * sigma - dhat
        else:
            u = u - kd * sigma / (np.linalg.norm(sigma) + eps)
        ddq = np.linalg.solve(D, u + d - C @ dq - G)
        if eps is None:
            return np.concatenate([dq, ddq, ki * sigma])
        return np.concatenate([dq, ddq])

    return rhs


def make_rhs(kd=12.0, kp=21.0, ki=10.0, d=(0.0, 0.0)):
    """Closed-loop right-hand side of controller (a) with the arm.

    Parameters
    ----------
    kd, kp, ki : float
        Gains of eq. 3.
    d : sequence of 2 floats
        Constant torque disturbance in N m.

    Returns
    -------
    callable
        ``rhs(t, x)`` with ``x = (q1, q2, dq1, dq2, z1, z2)``.
    """
    d = np.asarray(d, dtype=float)

    def rhs(t, x):
        q, dq, z = x[0:2], x[2:4], x[4:6]
        qd = 0.5 * np.array([np.sin(t), np.cos(t)])
        dqd = 0.5 * np.array([np.cos(t), -np.sin(t)])
        ddqd = -qd
        D, C, G = arm_terms(q, dq)
        v = ddqd + kd * (dqd - dq) + kp * (qd - q) + ki * z
        u = D @ v + C @ dq + G
        ddq = np.linalg.solve(D, u + d - C @ dq - G)
        return np.concatenate([dq, ddq, qd - q])

    return rhs


def make_pid_gravity_rhs(kp=100.0, kd=20.0, ki=5.0, d=(0.0, 0.0)):
    """Closed-loop right-hand side of PID plus gravity compensation.

    ``u = G(q) + kp (qd - q) + kd (dqd - dq) + ki z``, ``z' = qd - q``: the
    law of the package's contract example, written as a user would.

    Parameters
    ----------
    kp, kd, ki : float
        Gains.
    d : sequence of 2 floats
        Constant torque disturbance in N m.

    Returns
    -------
    callable
        ``rhs(t, x)`` with ``x = (q1, q2, dq1, dq2, z1, z2)``.
    """
    d = np.asarray(d, dtype=float)

    def rhs(t, x):
        q, dq, z = x[0:2], x[2:4], x[4:6]
        qd = 0.5 * np.array([np.sin(t), np.cos(t)])
        dqd = 0.5 * np.array([np.cos(t), -np.sin(t)])
        D, C, G = arm_terms(q, dq)
        u = G + kp * (qd - q) + kd * (dqd - dq) + ki * z
        ddq = np.linalg.solve(D, u + d - C @ dq - G)
        return np.concatenate([dq, ddq, qd - q])

    return rhs


def run_baseline(t_final=10.0, rtol=1e-8, atol=1e-10, kd=12.0, kp=21.0,
                 ki=10.0, d=(0.0, 0.0), controller="a"):
    """Simulate a controller with ``solve_ivp`` (RK45) on a 100 Hz grid.

    Parameters
    ----------
    t_final : float
        Simulated time in s.
    rtol, atol : float
        Solver tolerances.
    kd, kp, ki : float
        Gains of eq. 3 (controller (a) only; (b) and (c) use the paper's).
    d : sequence of 2 floats
        Constant torque disturbance in N m.
    controller : {'a', 'b', 'c', 'pid'}
        (a) inverse dynamics, (b) Lyapunov, (c) discontinuous with the
        boundary layer eps = 0.05, 'pid': PID plus gravity compensation
        (kp 100, kd 20, ki 5).

    Returns
    -------
    t : ndarray, shape (N,)
    x : ndarray, shape (6, N)
    nfev : int
    """
    n = int(np.ceil(t_final * 100 - 1e-9))
    t_eval = np.append(np.arange(n) / 100.0, t_final)
    if controller == "a":
        rhs, x0 = make_rhs(kd, kp, ki, d), np.zeros(6)
    elif controller == "b":
        rhs, x0 = make_lyapunov_rhs(d=d), np.zeros(6)
    elif controller == "pid":
        rhs, x0 = make_pid_gravity_rhs(d=d), np.zeros(6)
    else:
        rhs, x0 = make_lyapunov_rhs(d=d, eps=0.05), np.zeros(4)
    sol = solve_ivp(rhs, (0.0, t_final), x0,
                    method="RK45", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.t, sol.y, sol.nfev


# ---------------------------------------------------------------------------
# The n-link planar arm (issue 12), as a robotics student would write it:
# D(q) from the centre-of-mass Jacobians, C(q, dq) dq + G(q) by recursive
# Newton-Euler with zero acceleration.  Table I on every link.
# ---------------------------------------------------------------------------

def planar_terms(q, dq, n):
    """Return ``D(q)`` and ``h = C(q, dq) dq + G(q)`` of the planar n-link arm.

    Parameters
    ----------
    q, dq : ndarray, shape (n,)
        Joint angles (rad, joint i relative to link i - 1) and velocities.
    n : int
        Number of links (Table I on every link).

    Returns
    -------
    D : ndarray, shape (n, n)
    h : ndarray, shape (n,)
    """
    m, length, lc, inertia = M1, L1, LC1, I1
    theta = np.cumsum(q)
    w = np.cumsum(dq)
    c, s = np.cos(theta), np.sin(theta)
    D = np.zeros((n, n))
    for i in range(n):
        J = np.zeros((2, n))       # Jacobian of the centre of mass of link i
        for j in range(i + 1):
            r = np.full(i + 1 - j, length)
            r[-1] = lc
            J[0, j] = -np.sum(r * s[j:i + 1])
            J[1, j] = np.sum(r * c[j:i + 1])
        a = (np.arange(n) <= i).astype(float)
        D += m * J.T @ J + inertia * np.outer(a, a)
    # Newton-Euler, ddq = 0, gravity as an upward base acceleration
    acc = np.array([0.0, G0])
    a_com = np.zeros((n, 2))
    for i in range(n):
        e = np.array([c[i], s[i]])
        a_com[i] = acc - lc * w[i] ** 2 * e
        acc = acc - length * w[i] ** 2 * e
    force = np.zeros(2)
    moment = 0.0
    h = np.zeros(n)
    for i in range(n - 1, -1, -1):
        f_com = m * a_com[i]
        moment += (lc * (c[i] * f_com[1] - s[i] * f_com[0])
                   + length * (c[i] * force[1] - s[i] * force[0]))
        force = force + f_com
        h[i] = moment
    return D, h


def make_planar_rhs(n=3, kd=12.0, kp=21.0, ki=10.0, d=None):
    """Closed-loop right-hand side of controller (a) on the planar n-link arm.

    Parameters
    ----------
    n : int
        Number of links.
    kd, kp, ki : float
        Gains of eq. 3.
    d : sequence of n floats, optional
        Constant torque disturbance in N m (default zero).

    Returns
    -------
    callable
        ``rhs(t, x)`` with ``x = (q, dq, z)`` (3 n entries).
    """
    d = np.zeros(n) if d is None else np.asarray(d, dtype=float)
    phase = np.arange(n) * np.pi / 2

    def rhs(t, x):
        q, dq, z = x[:n], x[n:2 * n], x[2 * n:]
        qd = 0.5 * np.sin(t + phase)
        dqd = 0.5 * np.cos(t + phase)
        ddqd = -qd
        D, h = planar_terms(q, dq, n)
        v = ddqd + kd * (dqd - dq) + kp * (qd - q) + ki * z
        u = D @ v + h
        ddq = np.linalg.solve(D, u + d - h)
        return np.concatenate([dq, ddq, qd - q])

    return rhs


def run_planar_baseline(n=3, t_final=10.0, rtol=1e-8, atol=1e-10):
    """Simulate controller (a) on the planar n-link arm with ``solve_ivp``.

    Parameters
    ----------
    n : int
        Number of links.
    t_final : float
        Simulated time in s.
    rtol, atol : float
        Solver tolerances.

    Returns
    -------
    t : ndarray, shape (N,)
    x : ndarray, shape (3 n, N)
    nfev : int
    """
    k = int(np.ceil(t_final * 100 - 1e-9))
    t_eval = np.append(np.arange(k) / 100.0, t_final)
    sol = solve_ivp(make_planar_rhs(n), (0.0, t_final), np.zeros(3 * n),
                    method="RK45", t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(sol.message)
    return sol.t, sol.y, sol.nfev
