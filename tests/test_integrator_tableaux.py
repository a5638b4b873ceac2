"""The Co-Simulation integrator's Butcher tableaux in fmu_src/model.c against the order conditions
of Runge-Kutta theory (Butcher): for every rooted tree t with at most p vertices,
sum_i b_i Phi_i(t) = 1 / gamma(t), Phi the elementary weight and gamma the density of t.
The coefficients are read from the C source itself, so a mistyped digit fails here."""
import re
from fractions import Fraction
from functools import lru_cache
from pathlib import Path

import pytest

MODEL_C = Path(__file__).resolve().parents[1] / "fmu_src" / "model.c"


def braces(text: str, start: int):
    """The nested {...} lists of a C initializer from text[start] == '{': lists of item strings."""
    out, item, i = [], "", start + 1
    while True:
        ch = text[i]
        if ch == "{":
            sub, i = braces(text, i)
            out.append(sub)
            item = ""
        elif ch in ",}":
            if item.strip():
                out.append(item.strip())
            item = ""
            if ch == "}":
                return out, i
        else:
            item += ch
        i += 1


def number(expr: str) -> Fraction:
    """A C constant expression of the tableaux: a decimal or a quotient of two, signed."""
    assert re.fullmatch(r"-?[0-9.]+(\s*/\s*[0-9.]+)?", expr), expr
    parts = [Fraction(p.strip()) for p in expr.split("/")]
    return parts[0] / parts[1] if len(parts) == 2 else parts[0]


def tableau(name: str):
    """(stages, a (rows padded with zeros), b, c, fsal) of ButcherTableau ``name`` in model.c."""
    text = MODEL_C.read_text()
    match = re.search(r"static const ButcherTableau " + name + r" = ", text)
    assert match, name
    fields, _ = braces(text, match.end())
    stages = int(fields[0])
    a = [[number(x) for x in row] + [Fraction(0)] * (stages - len(row)) for row in fields[1]]
    a += [[Fraction(0)] * stages] * (stages - len(a))
    b = [number(x) for x in fields[2]] + [Fraction(0)] * (stages - len(fields[2]))
    c = [number(x) for x in fields[3]]
    return stages, a, b, c, int(fields[5])


@lru_cache(maxsize=None)
def trees(order: int) -> tuple:
    """The rooted trees with ``order`` vertices, each a sorted tuple of its subtrees."""
    if order == 1:
        return ((),)
    out = set()

    def forests(n: int, largest):
        """Multisets of trees with n vertices in all, as sorted tuples, members <= largest."""
        if n == 0:
            yield ()
            return
        for k in range(n, 0, -1):
            for t in trees(k):
                if largest is not None and (k, t) > largest:
                    continue
                for rest in forests(n - k, (k, t)):
                    yield ((k, t),) + rest
    for forest in forests(order - 1, None):
        out.add(tuple(sorted(t for _, t in forest)))
    return tuple(sorted(out))


def size(t) -> int:
    return 1 + sum(size(s) for s in t)


def density(t) -> int:
    g = size(t)
    for s in t:
        g *= density(s)
    return g


def weights(t, a, c):
    """Phi_i(t) for every stage i: the product over the subtrees s of sum_j a_ij Phi_j(s)."""
    stages = len(a)
    phi = [Fraction(1)] * stages
    for s in t:
        inner = weights(s, a, c)
        for i in range(stages):
            phi[i] *= sum(a[i][j] * inner[j] for j in range(stages))
    return phi


def residuals(name: str, order: int):
    stages, a, b, c, _ = tableau(name)
    out = []
    for p in range(1, order + 1):
        for t in trees(p):
            phi = weights(t, a, c)
            out.append((t, float(sum(bi * f for bi, f in zip(b, phi)) - Fraction(1, density(t)))))
    return out


def test_tree_counts():
    """1, 1, 2, 4, 9, 20, 48 rooted trees with 1..7 vertices (OEIS A000081)."""
    assert [len(trees(n)) for n in range(1, 8)] == [1, 1, 2, 4, 9, 20, 48]


@pytest.mark.parametrize("name, order", [("RK3", 3), ("RK4", 4), ("CMR6", 6)])
def test_tableau_has_its_order(name, order):
    """Every condition up to the method's order holds (CMR6's rationals to double precision),
    and the nodes are the rows' sums."""
    stages, a, b, c, _ = tableau(name)
    for t, r in residuals(name, order):
        assert abs(r) < 1e-14, (name, t, r)
    for i in range(stages):
        assert abs(float(sum(a[i]) - c[i])) < 2e-15, (name, i)


@pytest.mark.parametrize("name, order", [("RK3", 3), ("RK4", 4), ("CMR6", 6)])
def test_tableau_has_no_higher_order(name, order):
    """Some condition of the next order fails: the order is the stated one, not more."""
    assert max(abs(r) for t, r in residuals(name, order + 1)[-len(trees(order + 1)):]) > 1e-6


def test_cmr6_is_first_same_as_last():
    """CMR6's last stage is its result (a = b, c = 1): its right-hand side is the next step's first."""
    stages, a, b, c, fsal = tableau("CMR6")
    assert fsal == 1 and c[-1] == 1 and a[-1] == b and b[-1] == 0
