"""A straight-line program: the form every emitted law takes before it is printed as C or Python.

Matrix algebra is staged: each stage's entries become fresh temporaries, so the PSA recursion
stays a sequence of small bilinear steps instead of one exploding polynomial. Numbering is
sequential, so the same input gives the same program and the same bytes.
"""
from __future__ import annotations

from collections import Counter

import sympy as sp


class Program:
    def __init__(self, prefix: str = "t"):
        self.assign: list[tuple[sp.Symbol, sp.Expr]] = []
        self._prefix = prefix
        self._count = 0

    def let(self, expr) -> sp.Expr:
        expr = sp.sympify(expr)
        if expr.is_Number or expr.is_Symbol:
            return expr
        s = sp.Symbol(f"{self._prefix}{self._count}", real=True)
        self._count += 1
        self.assign.append((s, expr))
        return s

    def mat(self, M: sp.Matrix, symmetric: bool = False) -> sp.Matrix:
        """Each entry of M as a temporary (the lower triangle mirrors the upper when symmetric)."""
        out = sp.zeros(M.rows, M.cols)
        for i in range(M.rows):
            for j in range(M.cols):
                if symmetric and j < i:
                    out[i, j] = out[j, i]
                else:
                    out[i, j] = self.let(M[i, j])
        return out

    def prune(self, outputs) -> None:
        """Drop every assignment that no output depends on (dead code)."""
        live = set()
        for e in outputs:
            live |= sp.sympify(e).free_symbols
        keep = []
        for s, e in reversed(self.assign):
            if s in live:
                keep.append((s, e))
                live |= e.free_symbols
        self.assign = keep[::-1]

    def cse_block(self, exprs: list[sp.Expr]) -> list[sp.Expr]:
        """Common-subexpression elimination over a block of expressions (state functions)."""
        syms = sp.numbered_symbols(f"{self._prefix}c{self._count}_", real=True)
        reps, reduced = sp.cse(exprs, symbols=syms, order="canonical")
        sub = {}
        for s, e in reps:
            sub[s] = self.let(e.xreplace(sub))
        return [self.let(e.xreplace(sub)) for e in reduced]


def op_counts(exprs) -> Counter:
    """Float operations of a list of expressions, as a C compiler would evaluate them."""
    c = Counter()

    def walk(e):
        if e.is_Atom:
            return
        if e.is_Add:
            c["add"] += len(e.args) - 1
        elif e.is_Mul:
            num = [a for a in e.args if not (a.is_Pow and a.exp.is_negative)]
            if len(num) >= 2 and any(a == -1 for a in num):
                num = [a for a in num if a != -1]   # a negation folds into an add/sub
            c["mul"] += max(len(num) - 1, 0)     # each reciprocal factor counts as a division below
        elif e.is_Pow:
            if e.exp == -1:
                c["div"] += 1
            elif e.exp == sp.Rational(1, 2):
                c["sqrt"] += 1
            elif e.exp.is_Integer and e.exp > 0:
                c["mul"] += int(e.exp) - 1
            else:
                c["pow"] += 1
        elif isinstance(e, (sp.sin, sp.cos, sp.exp)):
            c[type(e).__name__] += 1
        for a in e.args:
            if not (e.is_Pow and a is e.exp):
                walk(a)

    for e in exprs:
        walk(e)
    return c
