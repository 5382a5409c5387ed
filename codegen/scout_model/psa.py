"""Power-series approximation (PSA) of the SDRE gain (Wernli & Cook 1975), numerically.

Around an expansion point x0: A(x) = A0 + dA(x), B(x) = B0 + dB(x) (the bookkeeping e = 1).
Matching powers of e in A^T K + K A - K S K + Q = 0, S = B R^-1 B^T = S0 + S1 + S2 with
S0 = B0 R^-1 B0^T, S1 = B0 R^-1 dB^T + dB R^-1 B0^T, S2 = dB R^-1 dB^T:
  order 0:  the ARE of (A0, B0, Q, R)                             -> K0 (constant)
  order k:  Acl^T Kk + Kk Acl = -Qk,   Acl = A0 - S0 K0 (constant)
            Qk = dA^T K(k-1) + K(k-1) dA - sum_{i=1}^{k-1} Ki S0 K(k-i)
                 - sum_{i=0}^{k-1} Ki S1 K(k-1-i) - sum_{i=0}^{k-2} Ki S2 K(k-2-i)
Gain truncated consistently in e:  G^(N) = R^-1 [B0^T K^(N) + dB^T K^(N-1)], K^(N) = sum Kk.
(Pairing the exact B(x) with a truncated K is inconsistent and wrecks the gain: control.md.)
This module is the numeric reference of the recursion; emit.py builds the same program as
straight-line code for the MCU.
"""
from __future__ import annotations

import numpy as np
from .riccati import riccati


class PSA:
    def __init__(self, A0, B0, Q, R):
        self.A0 = np.asarray(A0, float)
        self.B0 = np.asarray(B0, float)
        self.Q = np.asarray(Q, float)
        self.R = np.asarray(R, float)
        self.Rinv = np.linalg.inv(self.R)
        self.K0 = riccati(self.A0, self.B0, self.Q, self.R)
        self.S0 = self.B0 @ self.Rinv @ self.B0.T
        self.Acl = self.A0 - self.S0 @ self.K0
        if np.max(np.linalg.eigvals(self.Acl).real) >= 0:
            raise ValueError("the closed loop at the expansion point is not Hurwitz")
        # The Lyapunov operator X -> Acl^T X + X Acl is constant: invert it once (row-major vec:
        # vec(Acl^T X) = (Acl^T kron I) vec X, vec(X Acl) = (I kron Acl^T) vec X).
        n = self.Acl.shape[0]
        L = np.kron(self.Acl.T, np.eye(n)) + np.kron(np.eye(n), self.Acl.T)
        self.Linv = np.linalg.inv(L)

    def lyap(self, Qk):
        """Kk with Acl^T Kk + Kk Acl = -Qk, by the precomputed inverse operator."""
        n = self.Acl.shape[0]
        X = (self.Linv @ (-np.asarray(Qk, float)).ravel()).reshape(n, n)
        return (X + X.T) / 2

    def terms(self, dA, dB, order: int) -> list[np.ndarray]:
        Rinv, B0 = self.Rinv, self.B0
        S0 = self.S0
        S1 = B0 @ Rinv @ dB.T + dB @ Rinv @ B0.T
        S2 = dB @ Rinv @ dB.T
        K = [self.K0]
        for k in range(1, order + 1):
            Qk = dA.T @ K[k - 1] + K[k - 1] @ dA
            Qk -= sum((K[i] @ S0 @ K[k - i] for i in range(1, k)), np.zeros_like(S0))
            Qk -= sum((K[i] @ S1 @ K[k - 1 - i] for i in range(0, k)), np.zeros_like(S0))
            Qk -= sum((K[i] @ S2 @ K[k - 2 - i] for i in range(0, k - 1)), np.zeros_like(S0))
            K.append(self.lyap(Qk))
        return K

    def gain(self, dA, dB, order: int) -> np.ndarray:
        K = self.terms(dA, dB, order)
        KN = sum(K)
        KN1 = sum(K[:-1]) if order >= 1 else np.zeros_like(KN)
        return self.Rinv @ (self.B0.T @ KN + dB.T @ KN1)
