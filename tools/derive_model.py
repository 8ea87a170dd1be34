#!/usr/bin/env python3
"""Derive the biped's equations of motion with sympy and emit them as code.

Run at development time (``python tools/derive_model.py``); the outputs are committed:

* ``src/rollover/native/model_gen.h`` -- C functions for the hot path (integrator),
* ``src/rollover/model_gen.py``        -- the same expressions as numpy code (baseline, tests, outputs).

The derivation starts from the Lagrangian (paper eq. 13), not from MODEL.md's hand formulas, so
the tests that compare the two are an independent check. Model: three point masses (hip M, foot
masses m), coordinates q = (theta, psi, L1, L2), slope frame (x along the ground, y normal).

The rolled distance x_roll enters only through X(theta) = x_C(theta) - x0, whose derivative is the
support function D(theta) (paper eq. 11): X is a sympy Function whose ``fdiff`` returns D, so x_roll
drops out of the equations of motion exactly as the paper says. D, D', D'' are inputs evaluated by
the foot module (at theta for the stance foot, at -psi for the swing foot).
"""
from __future__ import annotations

import pathlib
import sympy as sp

ROOT = pathlib.Path(__file__).resolve().parents[1]
t = sp.symbols("t")


class D2f(sp.Function):
    """D''(angle): treated as a leaf (third derivative is never needed)."""


class D1f(sp.Function):
    def fdiff(self, argindex=1):
        return D2f(self.args[0])


class Df(sp.Function):
    """Support function D(angle) = sqrt(ra^2 sin^2 + rb^2 cos^2) (MODEL.md sec. 2)."""

    def fdiff(self, argindex=1):
        return D1f(self.args[0])


class Xf(sp.Function):
    """X(angle) = x_C(angle) - x0; dX/dangle = D (eq. 11)."""

    def fdiff(self, argindex=1):
        return Df(self.args[0])


# parameters, in the order of the C parameter vector P[] (see native/rollover_native.c)
Mh, mf, l, k, b, Lnat, e, g, sa, ca, ra, rb = sp.symbols("M m l k b Lnat e g sa ca ra rb", real=True)
PARAMS = [Mh, mf, l, k, b, Lnat, e, g, sa, ca, ra, rb]

th, ps, L1, L2 = (sp.Function(n)(t) for n in ("th", "ps", "L1", "L2"))
q = [th, ps, L1, L2]
qd = [sp.diff(v, t) for v in q]
qdd = [sp.diff(v, t, 2) for v in q]

# plain symbols that replace the functions of time in the emitted code
sq = sp.symbols("th ps L1 L2", real=True)
sqd = sp.symbols("thd psd L1d L2d", real=True)
sqdd = sp.symbols("thdd psdd L1dd L2dd", real=True)
# foot functions: stance foot at theta, swing foot at phi2 = -psi
Dt, Dt1, Dt2, Dp, Dp1, Dp2 = sp.symbols("Dt Dt1 Dt2 Dp Dp1 Dp2", real=True)
Xt, Xp = sp.symbols("Xt Xp", real=True)

# --- kinematics (MODEL.md sec. 3) -----------------------------------------------------------
u1 = sp.Matrix([sp.sin(th), sp.cos(th)])        # stance leg axis, foot -> hip
w2 = sp.Matrix([sp.sin(ps), -sp.cos(ps)])       # swing leg axis, hip -> foot
C1 = sp.Matrix([Xf(th), Df(th)])               # stance ellipse centre (eqs. 9-10), minus x0
H = C1 + (L1 - e) * u1                          # hip
P1 = C1 + (l - rb) * u1                         # stance foot mass (l above the foot bottom)
C2 = H + (L2 - e) * w2                          # swing ellipse centre
P2 = H + (L2 - e - l + rb) * w2                 # swing foot mass
bodies = [(Mh, H), (mf, P1), (mf, P2)]

vel = {id(r): r.diff(t) for _, r in bodies}
T = sum(sp.Rational(1, 2) * mass * (r.diff(t).T * r.diff(t))[0] for mass, r in bodies)
Vg = sum(g * mass * (r[0] * sa + r[1] * ca) for mass, r in bodies)
Vs = sp.Rational(1, 2) * k * ((L1 - Lnat) ** 2 + (L2 - Lnat) ** 2)
R = sp.Rational(1, 2) * b * (qd[2] ** 2 + qd[3] ** 2)
L = T - Vg - Vs

# --- Euler-Lagrange (eq. 13) -----------------------------------------------------------------
eom = [sp.diff(sp.diff(L, qdi), t) - sp.diff(L, qi) + sp.diff(R, qdi) for qi, qdi in zip(q, qd)]

# --- swing-foot contact constraints (eqs. 18-19) and ground reaction -------------------------
phi2 = -ps
s_vec = sp.Matrix([C2[0] - Xf(phi2), C2[1] - Df(phi2)])   # s_x, s_y (x0_2 is a constant)
s_dd = s_vec.diff(t, 2)
Ftot = sum((mass * r.diff(t, 2) for mass, r in bodies), sp.zeros(2, 1))   # plus Mtot g (sa, ca)


def to_symbols(expr):
    """Replace functions of time by the plain symbols of the emitted code."""
    rep = {}
    for a, s_ in zip(qdd, sqdd):
        rep[a] = s_
    for a, s_ in zip(qd, sqd):
        rep[a] = s_
    expr = expr.subs(rep)
    expr = expr.subs({D2f(th): Dt2, D1f(th): Dt1, Df(th): Dt, Xf(th): Xt,
                      D2f(-ps): Dp2, D1f(-ps): Dp1, Df(-ps): Dp, Xf(-ps): Xp})
    expr = expr.subs(dict(zip(q, sq)))
    return expr


def split_linear(exprs, acc):
    """exprs = A acc + c: return (A, c)."""
    exprs = [sp.expand(to_symbols(ex)) for ex in exprs]
    A = sp.Matrix([[sp.diff(ex, a) for a in acc] for ex in exprs])
    c = sp.Matrix([ex.subs({a: 0 for a in acc}) for ex in exprs])
    return A, c


Mq, bias = split_linear(eom, sqdd)            # M(q) q'' + bias = 0, bias = C q' + K + G
Pit, pibias = split_linear(list(s_dd), sqdd)  # s'' = Pi^T q'' + Pi'^T q'
Jf, hf = split_linear(list(Ftot), sqdd)       # sum m_i a_i = Jf q'' + hf
gap = to_symbols(s_vec[1])
pos = {name: to_symbols(r) for name, r in (("hip", H), ("m1", P1), ("c2", C2), ("m2", P2))}
energies = {"T": to_symbols(T), "Vg": to_symbols(Vg), "Vs": to_symbols(Vs)}

for ex in list(Mq) + list(bias):
    assert not ex.has(Xt) and not ex.has(Xp), "x_roll must drop out of eq. (13)"
assert all(not ex.has(Xt) and not ex.has(Xp) for ex in list(Pit) + list(pibias))


def simp(m):
    return sp.Matrix(m.shape[0], m.shape[1], [sp.trigsimp(sp.factor_terms(x)) for x in m])


Mq = simp(Mq)
Pit = simp(Pit)

# --- emit C ----------------------------------------------------------------------------------
INPUTS_C = """    const double th = q[0], ps = q[1], L1 = q[2], L2 = q[3];
    const double thd = q[4], psd = q[5], L1d = q[6], L2d = q[7];
    const double M = P[0], m = P[1], l = P[2], k = P[3], b = P[4], Lnat = P[5];
    const double e = P[6], g = P[7], sa = P[8], ca = P[9], ra = P[10], rb = P[11];
    const double Dt = f[0], Dt1 = f[1], Dt2 = f[2], Dp = f[3], Dp1 = f[4], Dp2 = f[5];
    (void)th; (void)ps; (void)L1; (void)L2; (void)thd; (void)psd; (void)L1d; (void)L2d;
    (void)M; (void)m; (void)l; (void)k; (void)b; (void)Lnat; (void)e; (void)g; (void)sa; (void)ca;
    (void)ra; (void)rb; (void)Dt; (void)Dt1; (void)Dt2; (void)Dp; (void)Dp1; (void)Dp2;
"""


def c_function(name, doc, outputs):
    """outputs: list of (array name, list of expressions)."""
    flat = [ex for _, exs in outputs for ex in exs]
    repl, red = sp.cse(flat, symbols=sp.numbered_symbols("w"), optimizations="basic")
    args = ", ".join(f"double *restrict {n}" for n, _ in outputs)
    lines = [f"/* {doc} */",
             f"static inline void {name}(const double *restrict q, const double *restrict P, "
             f"const double *restrict f, {args})", "{", INPUTS_C]
    for s_, ex in repl:
        lines.append(f"    const double {s_} = {sp.ccode(ex)};")
    i = 0
    for n, exs in outputs:
        for j in range(len(exs)):
            lines.append(f"    {n}[{j}] = {sp.ccode(red[i])};")
            i += 1
    lines.append("}\n")
    return "\n".join(lines)


def py_function(name, doc, outputs, extra_inputs=""):
    flat = [ex for _, exs in outputs for ex in exs]
    repl, red = sp.cse(flat, symbols=sp.numbered_symbols("w"), optimizations="basic")
    printer = sp.printing.numpy.NumPyPrinter({"fully_qualified_modules": True})
    lines = [f"def {name}(q, P, f{extra_inputs}):", f'    """{doc}"""',
             "    th, ps, L1, L2, thd, psd, L1d, L2d = (np.asarray(v, dtype=float) for v in q)",
             "    M, m, l, k, b, Lnat, e, g, sa, ca, ra, rb = P",
             "    Dt, Dt1, Dt2, Dp, Dp1, Dp2 = (np.asarray(v, dtype=float) for v in f)",
             "    zero = np.zeros(np.broadcast(th, ps, L1, L2, thd, psd, L1d, L2d).shape)"]
    for s_, ex in repl:
        lines.append(f"    {s_} = {printer.doprint(ex)}")
    outs = []
    i = 0
    for n, exs in outputs:
        items = []
        for _ in exs:
            items.append(f"zero + ({printer.doprint(red[i])})")
            i += 1
        outs.append(f"np.array([{', '.join(items)}])")
    lines.append(f"    return {', '.join(outs)}" if len(outs) > 1 else f"    return {outs[0]}")
    return "\n".join(lines) + "\n\n"


HEADER_C = """/* GENERATED by tools/derive_model.py from the Lagrangian -- do not edit by hand.
 * q = (theta, psi, L1, L2, theta', psi', L1', L2') [rad, m, rad/s, m/s]
 * P = (M, m, l, k, b, Lnat, e, g, sin a, cos a, ra, rb) [SI]; e is the leg-length reference
 *     (option B: e = rb, leg length from the foot bottom; option A: e = 0, from the centre).
 * f = (D, D', D'') of the stance foot at theta, then of the swing foot at -psi (MODEL.md sec. 2).
 */
#pragma once
"""

c_src = HEADER_C + "\n".join([
    c_function("gen_mass_matrix", "M(q), row-major 4x4 (eq. 13)", [("Mq", list(Mq))]),
    c_function("gen_bias", "C(q,q')q' + K(q) + G(q) (eq. 13), so that M q'' + bias = 0", [("h", list(bias))]),
    c_function("gen_contact2", "swing-foot contact: Pi^T (2x4 row-major, eq. 21), Pi'^T q' (2), gap s_y",
               [("Pit", list(Pit)), ("pib", list(pibias)), ("gap", [gap])]),
    c_function("gen_grf", "sum_i m_i a_i = Jf q'' + hf (slope frame); ground force = that + Mtot g (sa, ca)",
               [("Jf", list(Jf)), ("hf", list(hf))]),
    c_function("gen_hip_height", "hip height above the ground (slope normal), m", [("y", [pos["hip"][1]])]),
])
(ROOT / "src/rollover/native/model_gen.h").write_text(c_src)

HEADER_PY = '''"""GENERATED by tools/derive_model.py from the Lagrangian -- do not edit by hand.

Vectorised numpy versions of the model terms (same expressions as native/model_gen.h).
q = (theta, psi, L1, L2, theta', psi', L1', L2'); P = (M, m, l, k, b, Lnat, e, g, sin a, cos a, ra, rb);
f = (D, D', D'') of the stance foot at theta and of the swing foot at -psi; X = (X(theta), X(-psi)),
X(angle) = x_C(angle) - x0 (m). Positions are in the slope frame relative to the stance contact
reference x0. Energies in J, positions in m.
"""
import numpy
import numpy as np


'''
py_src = HEADER_PY + "".join([
    py_function("mass_matrix", "M(q) as a flat 16-array (row-major), eq. 13.", [("Mq", list(Mq))]),
    py_function("bias", "C q' + K + G (eq. 13).", [("h", list(bias))]),
    py_function("contact2", "Pi^T (flat 8), Pi'^T q' (2), gap (1) of the swing foot (eqs. 18-21).",
                [("Pit", list(Pit)), ("pib", list(pibias)), ("gap", [gap])]),
    py_function("grf_terms", "Jf (flat 8), hf (2): sum_i m_i a_i = Jf q'' + hf.", [("Jf", list(Jf)), ("hf", list(hf))]),
])
# positions and energies need X as well
px = [sp.Symbol("Xt"), sp.Symbol("Xp")]
pos_exprs = [ex for n in ("hip", "m1", "c2", "m2") for ex in pos[n]]
py_src += py_function("positions", "Slope-frame (x - x0, y) of hip, stance foot mass, swing centre, swing foot mass (flat 8).",
                      [("pos", pos_exprs)], extra_inputs=", X").replace(
    "    zero =", "    Xt, Xp = (np.asarray(v, dtype=float) for v in X)\n    zero =")
py_src += py_function("energies", "Kinetic, gravitational (relative to x0 = 0, y = 0), spring energy (J).",
                      [("E", [energies["T"], energies["Vg"], energies["Vs"]])], extra_inputs=", X").replace(
    "    zero =", "    Xt, Xp = (np.asarray(v, dtype=float) for v in X)\n    zero =")
(ROOT / "src/rollover/model_gen.py").write_text(py_src)
print("wrote native/model_gen.h and model_gen.py")
