"""Closed form of one classic RK4 step of the quadrotor (MATH.md §4, §6).

Regenerates the coefficients used by `Quadrotor::step` in src/quadrotor.rs.

With the body rates ω held over the step, S = sk(ω) is constant and
S³ = −σ S (σ = |ω|²), so every stage quantity is a polynomial in S (reduced to
degree 2) applied to v, n = Rᵀe3 and e3. Polynomials in S commute, so S is
treated as a scalar symbol s modulo s³ + σ s. Run: python3 rk4_quadrotor.py
(needs sympy).
"""

import sympy as sp

s, h, sig, g, a = sp.symbols("s h sigma g a")


def red(p):
    """Reduce a polynomial in s modulo s³ + σ s."""
    return sp.expand(sp.rem(sp.Poly(sp.expand(p), s), sp.Poly(s**3 + sig * s, s)).as_expr())


def comb(*terms):
    """Linear combination of body vectors {basis: polynomial in S}."""
    out = {}
    for c, vec in terms:
        for k, p in vec.items():
            out[k] = red(out.get(k, 0) + c * p)
    return out


def apply(poly, vec):
    return {k: red(poly * p) for k, p in vec.items()}


V = {"v": sp.Integer(1), "n": sp.Integer(0), "e3": sp.Integer(0)}
N = {"v": sp.Integer(0), "n": sp.Integer(1), "e3": sp.Integer(0)}
E = {"v": sp.Integer(0), "n": sp.Integer(0), "e3": sp.Integer(1)}

# Stage attitudes R_i = R A_i of the textbook RK4 on Ṙ = R S.
A = [
    sp.Integer(1),
    1 + h / 2 * s,
    1 + h / 2 * s + h**2 / 4 * s**2,
    1 + h * s + h**2 / 2 * s**2 + h**3 / 4 * s**3,
]


def kv(i, vi):
    """v̇ at stage i: −S v_i + g A_iᵀ n − a e3 (A_iᵀ = A_i(−S))."""
    return comb((1, apply(-s, vi)), (g, apply(A[i].subs(s, -s), N)), (-a, E))


k1 = kv(0, V)
v2 = comb((1, V), (h / 2, k1))
k2 = kv(1, v2)
v3 = comb((1, V), (h / 2, k2))
k3 = kv(2, v3)
v4 = comb((1, V), (h, k3))
k4 = kv(3, v4)
v_plus = comb((1, V), (h / 6, k1), (h / 3, k2), (h / 3, k3), (h / 6, k4))
# p⁺ = p + h/6 Σ wᵢ R Aᵢ vᵢ = p + R · dp_body
dp_body = comb((h / 6, apply(A[0], V)), (h / 3, apply(A[1], v2)), (h / 3, apply(A[2], v3)), (h / 6, apply(A[3], v4)))
P = red(1 + h * s + h**2 / 2 * s**2 + h**3 / 6 * s**3 + h**4 / 24 * s**4)

print("R⁺ = R P(S), P =", sp.collect(P, s))
for name, vec in [("v⁺", v_plus), ("dp_body", dp_body)]:
    print(name)
    for k in ["v", "n", "e3"]:
        poly = sp.Poly(vec[k], s)
        for deg in range(3):
            print(f"  {k:2} S^{deg}: {sp.factor(poly.coeff_monomial(s**deg))}")
