"""SymPy derivation of one generic link for each ideal boundary condition.

A link is a strut of two rigid pieces (Sec. 2.3): the top piece (``m_t``, ``I_t``, CM
``eta_t L`` from the base joint) is fixed to the pin end of the axial spring ``k`` and
dashpot ``c``; the bottom piece (``m_b``, ``I_b``, CM ``eta_b L`` from the base) is fixed
to the base end. Spin about the strut axis is neglected (U joint at the payload).

For both ideal boundary conditions the strut's configuration follows from the pin
position alone, so the link is described by the pin displacement ``u`` (space frame)
and its rates ``v = u'``, ``a = u''``:

``pin-slider``
    Planar base joint normal to the strut (Sec. 3): the strut keeps its direction
    ``n``; the top piece moves with the pin, the bottom piece and the base joint move
    with the transverse part ``(E - n n^T) u``. Spring compression ``n . u``.
``pin-pin``
    Spherical base joint fixed at ``B0 = P0 + L n``: the strut turns about it with
    direction ``e = (B0 - P)/|B0 - P|``; compression ``L - |B0 - P|``. The paper derives
    this only in 2D (Sec. 2.3) and simulated the 3D case in ADAMS.

From the kinetic energy ``T``, spring energy ``V`` and Rayleigh dissipation ``D`` of the
strut, Lagrange's equations in ``u`` give the force the pin applies to the strut,
``Lambda = M_s(u) a + h(u, v)``; the strut applies ``f_pin = -Lambda`` to the payload
(for the pin-slider BC this is exactly the paper's eq. for ``f_P,i``). A free-body
balance of the strut gives the wrench on the base: force ``Lambda - p'`` (``p`` the
strut's linear momentum) and the joint's reaction couple from the angular momentum
about the base joint. The payload's Newton-Euler equations then close the system (see
:mod:`hexlin.engines` and :mod:`hexlin.timedomain`).

Linearisation about rest (no preload) gives, per link, ``M_s``, ``C_s = dh/dv``,
``K_s = dh/du`` and the base-wrench maps; with the pin Jacobian ``J = [E, -[d x]]`` of
the payload coordinates ``q = [translation, small rotation]`` (space frame) they become
the link's mass, damping and stiffness contributions ``J^T M_s J`` ... and its output
rows. Everything is turned into vectorised numpy functions once per process
(``lambdify`` with ``cse``), taking arrays of link parameters.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace

import sympy as sp

from ..conventions import BOUNDARY_CONDITIONS
from ..errors import shown

#: Parameter order of every numeric link function: direction n, pin d (space frame,
#: relative to the payload CM), reference point G, then the Table 2 strut fields.
PARAMETERS = ("n1", "n2", "n3", "d1", "d2", "d3", "g1", "g2", "g3",
              "L", "k", "c", "eta_t", "m_t", "I_t", "eta_b", "m_b", "I_b")


def skew(w) -> sp.Matrix:
    """The paper's skew-symmetric operator: ``skew(w) @ z == w x z`` (symbolic).

    Parameters
    ----------
    w : sequence of 3 sympy expressions
        The vector whose cross product the matrix represents.

    Returns
    -------
    sympy.Matrix
        3x3; :func:`hexlin.kinematics.skew` is the numeric counterpart.
    """
    return sp.Matrix([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def _symbols():
    p = SimpleNamespace(**{name: sp.Symbol(name, real=True) for name in PARAMETERS})
    p.L = sp.Symbol("L", positive=True)
    p.n = sp.Matrix([p.n1, p.n2, p.n3])
    p.d = sp.Matrix([p.d1, p.d2, p.d3])
    p.g = sp.Matrix([p.g1, p.g2, p.g3])
    p.u = sp.Matrix(sp.symbols("u1:4", real=True))
    p.v = sp.Matrix(sp.symbols("v1:4", real=True))
    p.a = sp.Matrix(sp.symbols("a1:4", real=True))
    return p


def strut_kinematics(bc: str, p) -> SimpleNamespace:
    """Positions of the pin, base joint and piece CMs, strut direction and compression.

    All positions are measured from the pin's rest position ``P0`` (space frame).

    Parameters
    ----------
    bc : str
        ``"pin-slider"`` or ``"pin-pin"``.
    p : types.SimpleNamespace
        The symbols (see ``_symbols``).

    Returns
    -------
    types.SimpleNamespace
        ``pin``, ``base``, ``top``, ``bottom`` positions, direction ``e`` and
        ``compression``.
    """
    n, u, L = p.n, p.u, p.L
    if bc == "pin-slider":
        e = n
        base = L * n + u - n * (n.dot(u))
        compression = n.dot(u)
    elif bc == "pin-pin":
        chord = L * n - u
        # |L n - u| with n . n = 1 used, so that the rest length is exactly L
        length = sp.sqrt(L ** 2 - 2 * L * n.dot(u) + u.dot(u))
        e = chord / length
        base = L * n
        # L - length, written without the cancellation of two nearly equal lengths (a
        # micrometre of compression on a metre-long strut keeps all its digits)
        compression = (2 * L * n.dot(u) - u.dot(u)) / (L + length)
    else:
        raise ValueError(bc)
    pin = u
    top = pin + (1 - p.eta_t) * L * e
    bottom = base - p.eta_b * L * e
    return SimpleNamespace(pin=pin, base=base, e=e, top=top, bottom=bottom,
                           compression=compression)


def _unit_direction(expr, p):
    """Simplify an expression polynomial in ``n`` using ``n . n = 1``."""
    numerator, denominator = sp.fraction(sp.cancel(sp.together(expr)))
    unit = [p.n1 ** 2 + p.n2 ** 2 + p.n3 ** 2 - 1]
    def reduce(e):
        return sp.reduced(sp.expand(e), unit, p.n1, p.n2, p.n3)[1]
    return sp.factor(reduce(numerator) / reduce(denominator))


def _pieces(bc: str, p):
    """Kinematics of the strut as Jacobians in ``u`` (Kane / Newton-Euler form)."""
    kin = strut_kinematics(bc, p)
    jac = {name: getattr(kin, name).jacobian(p.u) for name in ("pin", "base", "top", "bottom")}
    jac["omega"] = skew(kin.e) * kin.e.jacobian(p.u)  # omega = e x e' (no spin)
    grad = sp.Matrix([kin.compression]).jacobian(p.u).T
    return kin, jac, grad


@functools.cache
def derive(bc: str) -> SimpleNamespace:
    """Linearised equations of one generic link with boundary condition ``bc``.

    The strut's Newton-Euler equations in virtual-power (Kane) form: with piece
    velocities ``J_j v`` and strut angular velocity ``J_omega v``, the force of the pin on
    the strut is ``Lambda = sum_j m_j J_j^T r_j'' + (I_t + I_b) J_omega^T omega'
    + (k delta + c delta') grad(delta)``. At rest (no preload) this is
    ``M0 a + C0 v + K0 u``.

    Returns
    -------
    types.SimpleNamespace
        ``symbols``; 3x3 ``M0``, ``C0``, ``K0``; base maps ``force_uva`` and
        ``couple_uva`` (tuples of three 3x3 matrices multiplying ``u, v, a``); the link's
        contributions in payload coordinates (``mass``, ``damping``, ``stiffness``, 6x6;
        ``wrench_q``, ``wrench_v``, ``wrench_a``, 9x6: base force, joint couple on the
        base and moment of the base force about G); ``velocity_jacobians`` of the pieces
        in payload coordinates and their ``rest_positions`` (for momentum checks).
    """
    if bc not in BOUNDARY_CONDITIONS:
        raise ValueError(f"unknown boundary condition {shown(bc)}")
    p = _symbols()
    kin, jac, grad = _pieces(bc, p)
    rest = {s: 0 for s in p.u}
    def at_rest(m):
        return m.subs(rest).applyfunc(lambda e: _unit_direction(e, p))
    J0 = {name: at_rest(m) for name, m in jac.items()}
    grad0 = at_rest(grad)
    inertia = p.I_t + p.I_b
    M0 = at_rest(p.m_t * J0["top"].T * J0["top"] + p.m_b * J0["bottom"].T * J0["bottom"]
                 + inertia * J0["omega"].T * J0["omega"])
    K0, C0 = p.k * grad0 * grad0.T, p.c * grad0 * grad0.T
    zero = sp.zeros(3, 3)
    lam_uva = (K0, C0, M0)
    # Base force = Lambda - (rate of the strut's linear momentum); linear part:
    momentum_a = p.m_t * J0["top"] + p.m_b * J0["bottom"]
    force_uva = (K0, C0, at_rest(M0 - momentum_a))
    # Couple of the base on the strut from the angular momentum about the base joint;
    # the base receives minus it. Arms at rest times first-order accelerations.
    arms = {name: at_rest(getattr(kin, name) - kin.base) for name in ("pin", "top", "bottom")}
    h_rate_a = (skew(arms["top"]) * p.m_t * J0["top"] + skew(arms["bottom"]) * p.m_b
                * J0["bottom"] + inertia * J0["omega"])
    couple_uva = tuple(at_rest(-(h_rate if i == 2 else zero) + skew(arms["pin"]) * lam)
                       for i, (lam, h_rate) in enumerate(zip(lam_uva, (zero, zero, h_rate_a))))

    # Payload coordinates q = [dx, dy, dz, phi_x, phi_y, phi_z] (space frame, small
    # rotation about the CM): the pin moves by u = J q.
    J = sp.Matrix.hstack(sp.eye(3), -skew(p.d))
    arm_G = skew(p.d + p.L * p.n - p.g)
    wrench = [sp.Matrix.vstack(F * J, Cp * J, arm_G * F * J)
              for F, Cp in zip(force_uva, couple_uva)]
    return SimpleNamespace(
        bc=bc, symbols=p, M0=M0, C0=C0, K0=K0, force_uva=force_uva, couple_uva=couple_uva,
        J=J, mass=J.T * M0 * J, damping=J.T * C0 * J, stiffness=J.T * K0 * J,
        wrench_q=wrench[0], wrench_v=wrench[1], wrench_a=wrench[2])


@functools.cache
def derive_nonlinear(bc: str) -> SimpleNamespace:
    """Nonlinear equations of one generic link (no simplification; for lambdify).

    Returns
    -------
    types.SimpleNamespace
        ``M_s(u)`` and ``h(u, v)`` with ``Lambda = M_s a + h`` the force of the pin on
        the strut (the payload receives ``-Lambda``); ``base_force(u, v, a)`` and
        ``base_couple(u, v, a)`` on the base; kinetic and spring energies ``T``, ``V``.
    """
    p = derive(bc).symbols
    kin, jac, grad = _pieces(bc, p)
    kappa = {name: (m * p.v).jacobian(p.u) * p.v for name, m in jac.items()}
    acc = {name: jac[name] * p.a + kappa[name] for name in jac}
    inertia = p.I_t + p.I_b
    delta_rate = (grad.T * p.v)[0]
    M_s = (p.m_t * jac["top"].T * jac["top"] + p.m_b * jac["bottom"].T * jac["bottom"]
           + inertia * jac["omega"].T * jac["omega"])
    h = (p.m_t * jac["top"].T * kappa["top"] + p.m_b * jac["bottom"].T * kappa["bottom"]
         + inertia * jac["omega"].T * kappa["omega"]
         + (p.k * kin.compression + p.c * delta_rate) * grad)
    lam = M_s * p.a + h
    base_force = lam - p.m_t * acc["top"] - p.m_b * acc["bottom"]
    def arm(r):
        return r - kin.base
    couple_on_strut = (arm(kin.top).cross(p.m_t * acc["top"])
                       + arm(kin.bottom).cross(p.m_b * acc["bottom"])
                       + inertia * acc["omega"] - arm(kin.pin).cross(lam))
    omega = jac["omega"] * p.v
    v_top, v_bottom = jac["top"] * p.v, jac["bottom"] * p.v
    T = (p.m_t * v_top.dot(v_top) + p.m_b * v_bottom.dot(v_bottom)
         + inertia * omega.dot(omega)) / 2
    V = p.k * kin.compression ** 2 / 2
    return SimpleNamespace(M_s=M_s, h=h, base_force=base_force, base_couple=-couple_on_strut,
                           T=T, V=V)


def moving_base_kinematics(bc: str, p) -> SimpleNamespace:
    """The strut's configuration from the pin motion ``u`` and a moving base.

    The base joint's base-fixed point (at rest ``B0 = P0 + L n``) is displaced by ``ub``
    and the base turns by the small rotation ``th`` (both space frame). Positions are
    measured from ``P0``.

    ``pin-slider``
        The planar joint's plane turns with the base: the strut direction is
        ``e = n + th x n`` (first order), the base joint is where the line from the pin
        along ``e`` meets the plane through ``B0 + ub``, at ``l = e . (L n + ub - u)``
        from the pin; compression ``L - l``.
    ``pin-pin``
        The spherical joint is at ``B0 + ub``; the base's rotation does not reach the
        strut. ``e`` is the unit chord, compression ``L - |L n + ub - u|``.

    Parameters
    ----------
    bc : str
    p : types.SimpleNamespace
        The symbols, with ``ub`` and ``th`` added (see :func:`derive_plant`).

    Returns
    -------
    types.SimpleNamespace
        ``top``, ``bottom`` positions, direction ``e`` and ``compression``.
    """
    n, u, L, ub = p.n, p.u, p.L, p.ub
    if bc == "pin-slider":
        e = n + skew(p.th) * n
        length = e.dot(L * n + ub - u)
        base = u + length * e
    elif bc == "pin-pin":
        chord = L * n + ub - u
        length = sp.sqrt(L ** 2 + 2 * L * n.dot(ub - u) + (ub - u).dot(ub - u))
        e = chord / length
        base = L * n + ub
    else:
        raise ValueError(bc)
    top = u + (1 - p.eta_t) * L * e
    bottom = base - p.eta_b * L * e
    return SimpleNamespace(e=e, top=top, bottom=bottom, compression=L - length)


@functools.cache
def derive_plant(bc: str) -> SimpleNamespace:
    """Rest Jacobians of one generic link in ``xi = [u, ub, th]`` (pin, base motions).

    Everything the plants need follows from these (small motions, no preload): the
    link's kinetic energy ``(m_t |J_top xi'|^2 + m_b |J_bottom xi'|^2 + (I_t + I_b)
    |J_omega xi'|^2) / 2``, its spring energy ``k (grad . xi)^2 / 2`` (``grad`` of the
    compression), dissipation ``c (grad . xi')^2 / 2`` and the actuator's virtual work
    ``-f grad . delta xi`` (``f`` > 0 extends the strut). The generalised forces
    conjugate to ``ub`` and ``th`` are the force and couple of the base on the strut,
    so the same matrices give the base wrench under any input, including base motion.

    Returns
    -------
    types.SimpleNamespace
        ``symbols`` (those of :func:`derive`, plus ``ub``, ``th``); ``J_top``,
        ``J_bottom``, ``J_omega`` (3x9) and ``grad`` (9x1), all at rest.
    """
    if bc not in BOUNDARY_CONDITIONS:
        raise ValueError(f"unknown boundary condition {bc!r}")
    p = derive(bc).symbols
    if not hasattr(p, "ub"):
        p.ub = sp.Matrix(sp.symbols("ub1:4", real=True))
        p.th = sp.Matrix(sp.symbols("th1:4", real=True))
    kin = moving_base_kinematics(bc, p)
    xi = sp.Matrix.vstack(p.u, p.ub, p.th)
    rest = {s: 0 for s in xi}

    def at_rest(m):
        return m.jacobian(xi).subs(rest).applyfunc(lambda e: _unit_direction(e, p))
    e_rate = kin.e.jacobian(xi).subs(rest).applyfunc(lambda e: _unit_direction(e, p))
    n = p.n
    return SimpleNamespace(bc=bc, symbols=p, J_top=at_rest(kin.top),
                           J_bottom=at_rest(kin.bottom), J_omega=skew(n) * e_rate,
                           grad=at_rest(sp.Matrix([kin.compression])).T)
