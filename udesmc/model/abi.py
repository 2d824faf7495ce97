"""The model kernel's exported C functions, described once (:mod:`udesmc.model.cabi`).

Both the code generator (the prototypes placed into the generated ``kernel.c`` source) and the
loader (the ctypes argtypes, :mod:`udesmc.model.runtime`) read :data:`MODEL_FUNCTIONS`, so the two
cannot disagree. Shapes are written in the kernel's named dimensions: n configurations, N
generalised coordinates, K joints, P parameters.
"""

from __future__ import annotations

from .cabi import Arg, CFunction

__all__ = ["MODEL_FUNCTIONS"]

_P, _Q, _H = ("P",), ("n", "N"), ("n", "N", "N")
_AMP = ("K",)
#: The exported functions of the model kernel (``kernel.c``): ctypes argtypes and the C prototypes
#: in the generated source both come from here.
MODEL_FUNCTIONS = (
    CFunction("udesmc_hc", "void", (Arg("n", "long"), Arg("p", "const double *", _P), Arg("q", "const double *", _Q),
                                     Arg("qd", "const double *", _Q), Arg("H", "double *", _H),
                                     Arg("c", "double *", _Q)),
              "mass matrix H and velocity terms c of n configurations, Eq. (1)-(4)"),
    CFunction("udesmc_fd", "long", (Arg("n", "long"), Arg("p", "const double *", _P), Arg("q", "const double *", _Q),
                                    Arg("qd", "const double *", _Q), Arg("Q", "const double *", _Q),
                                    Arg("amp", "const double *", _AMP, optional=True), Arg("wn", "double"),
                                    Arg("qdd", "double *", _Q)),
              "forward dynamics qdd = H^-1 (Q - c) (+ amp sin(wn theta)); the number of failed Cholesky factorisations"),
)
