"""Translate sympy expressions to CasADi SX expressions.

Only the functions mechanics needs are translated; anything else is refused
with an error naming it, so a model never silently evaluates something other
than what was written.
"""

from __future__ import annotations

import math

import casadi as ca
import sympy as sp

__all__ = ["TranslationError", "to_casadi", "SUPPORTED_FUNCTIONS"]


class TranslationError(ValueError):
    """A sympy expression uses something the translator does not support."""


_UNARY = {
    sp.sin: ca.sin, sp.cos: ca.cos, sp.tan: ca.tan,
    sp.asin: ca.asin, sp.acos: ca.acos, sp.atan: ca.atan,
    sp.sinh: ca.sinh, sp.cosh: ca.cosh, sp.tanh: ca.tanh,
    sp.exp: ca.exp, sp.log: ca.log, sp.Abs: ca.fabs,
}

SUPPORTED_FUNCTIONS = tuple(sorted([f.__name__ for f in _UNARY]
                                   + ["atan2", "sqrt (Pow)", "Pow", "Min", "Max", "Piecewise"]))


def to_casadi(expr: sp.Expr, symbols: dict[sp.Symbol, ca.SX]) -> ca.SX:
    """The CasADi expression equal to ``expr``, with ``symbols`` mapping sympy symbols to SX.

    Shared subexpressions are translated once (the result is a DAG).

    Raises
    ------
    TranslationError
        For a function, symbol or construct that is not supported.
    """
    memo: dict[sp.Basic, ca.SX] = {}

    def go(e: sp.Basic) -> ca.SX:
        hit = memo.get(e)
        if hit is not None:
            return hit
        out = _translate_node(e, go, symbols)
        memo[e] = out
        return out

    return go(sp.sympify(expr))


def _translate_node(e, go, symbols):
    if isinstance(e, sp.Symbol):
        try:
            return symbols[e]
        except KeyError:
            raise TranslationError(f"symbol {e} is neither a coordinate, the parameter nor a fixed "
                                   "parameter") from None
    if e in (sp.oo, -sp.oo, sp.zoo, sp.nan):
        raise TranslationError(f"the expression contains {e}, which is not a finite number")
    if e.is_Number or e in (sp.pi, sp.E):
        if e.is_real is False:
            raise TranslationError(f"the number {e} is not a finite real number")
        value = float(e)
        if not math.isfinite(value):
            raise TranslationError(f"the number {e} is not a finite real number (nan or oo)")
        return ca.SX(value)
    if isinstance(e, sp.Add):
        args = [go(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(e, sp.Mul):
        args = [go(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if isinstance(e, sp.Pow):
        base, expo = e.args
        b = go(base)
        if expo == sp.Rational(1, 2):
            return ca.sqrt(b)
        if expo == sp.Rational(-1, 2):
            return 1 / ca.sqrt(b)
        if expo.is_Integer:
            k = int(expo)
            if k == 2:
                return b * b
            if k == -1:
                return 1 / b
            return ca.constpow(b, ca.SX(k))
        if expo.is_Number:
            return ca.constpow(b, ca.SX(float(expo)))
        return ca.power(b, go(expo))
    if isinstance(e, sp.atan2):
        y, x = e.args
        return ca.atan2(go(y), go(x))
    if isinstance(e, (sp.Min, sp.Max)):
        f = ca.fmin if isinstance(e, sp.Min) else ca.fmax
        args = [go(a) for a in e.args]
        out = args[0]
        for a in args[1:]:
            out = f(out, a)
        return out
    if isinstance(e, sp.Piecewise):
        return _piecewise(e, go)
    f = _UNARY.get(e.func)
    if f is not None:
        return f(go(e.args[0]))
    name = getattr(e.func, "__name__", type(e).__name__)
    raise TranslationError(f"sympy function {name!r} (in {e}) is not supported; supported: "
                           + ", ".join(SUPPORTED_FUNCTIONS))


def _piecewise(e: sp.Piecewise, go) -> ca.SX:
    """Piecewise as nested if_else; the last condition must be True (an 'otherwise')."""
    pieces = list(e.args)
    if pieces[-1].cond is not sp.true:
        raise TranslationError(f"Piecewise {e} has no 'otherwise' (True) branch; add one so "
                               "the expression is defined everywhere")
    out = go(pieces[-1].expr)
    for piece in reversed(pieces[:-1]):
        out = ca.if_else(_condition(piece.cond, go), go(piece.expr), out)
    return out


def _condition(c, go):
    if isinstance(c, sp.StrictLessThan):
        return go(c.lhs) < go(c.rhs)
    if isinstance(c, sp.LessThan):
        return go(c.lhs) <= go(c.rhs)
    if isinstance(c, sp.StrictGreaterThan):
        return go(c.lhs) > go(c.rhs)
    if isinstance(c, sp.GreaterThan):
        return go(c.lhs) >= go(c.rhs)
    if isinstance(c, sp.And):
        out = _condition(c.args[0], go)
        for a in c.args[1:]:
            out = ca.logic_and(out, _condition(a, go))
        return out
    if isinstance(c, sp.Or):
        out = _condition(c.args[0], go)
        for a in c.args[1:]:
            out = ca.logic_or(out, _condition(a, go))
        return out
    raise TranslationError(f"Piecewise condition {c} is not supported; use <, <=, >, >=, And, Or")
