"""``udesmc design``: gains for one joint from desired poles (Eq. 24-31), in two forms.

* ``--observer-poles=P1,P2 --tf T --lambda L``: the paper's way (observer poles and t_f in; K, L out),
  with the spectrum of the printed error system (``poles``) and of the loop as implemented.
* ``--estimator-poles=P1,P2,P3 --lambda L``: places the observer and UDE together as they are
  implemented and returns the observer gain and t_f that do it.

Write negative values with ``=`` (``--observer-poles=-20,-55``) so they are not read as options.
Complex poles are written like ``-3+4j,-3-4j``.
"""

from __future__ import annotations

from ._common import add_common, add_parser, print_json, print_table
from ..errors import DesignError

__all__ = ["register", "run", "parse_poles"]


def register(sub) -> None:
    p = add_parser(sub, "design", "turn desired poles and t_f into the gains of one joint (Eq. 24-31)",
                   __doc__.split("\n\n", 1)[1])
    form = p.add_mutually_exclusive_group(required=True)
    form.add_argument("--observer-poles", metavar="P1,P2",
                      help="desired eigenvalues of A - L C (1/s), e.g. --observer-poles=-20,-55")
    form.add_argument("--estimator-poles", metavar="P1,P2,P3",
                      help="desired poles of the observer + UDE as implemented (1/s); gives L and t_f")
    p.add_argument("--lambda", dest="lam", type=str, required=True, metavar="L", help="sliding-surface slope (1/s)")
    p.add_argument("--tf", type=str, default=None, help="UDE time constant t_f (s); with --observer-poles")
    p.add_argument("--eta0", type=str, default=None,
                   help="reaching gain eta_0 (rad/s^2), default 0.1, or the margin when --margin is given")
    p.add_argument("--margin", type=str, default=None, metavar="M",
                   help="require every eigenvalue (switching term linearised) left of -M (1/s); refused otherwise")
    p.add_argument("--D", type=str, default="0.005", help="bound of the UDE error (rad/s^2), default 0.005")
    p.add_argument("--b", type=str, default="1.0", help="nominal input gain b (1/(kg m^2)), default 1")
    add_common(p, params=False)
    p.set_defaults(func=run)


def _number(text: str, option: str) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise DesignError(f"{option} = {text!r}: not a number") from None


def parse_poles(text: str, option: str, count: int) -> list[complex]:
    """'-20,-55' -> [-20, -55]; complex values like '-3+4j' accepted.

    Parameters
    ----------
    text : str
        The option's value, comma-separated poles (1/s).
    option : str
        The option's name, for the error message.
    count : int
        How many poles the option needs.

    Returns
    -------
    list of complex
        The poles, each in the open left half-plane.

    Raises
    ------
    DesignError
        If the count is wrong, a value is not a number or a pole is not in the open left half-plane.

    Examples
    --------
    >>> from udesmc.cli.design import parse_poles
    >>> parse_poles("-20,-55", "--observer-poles", 2)
    [(-20+0j), (-55+0j)]
    """
    from ..control._checks import check_open_lhp

    parts = [s.strip() for s in str(text).split(",") if s.strip()]
    if len(parts) != count:
        raise DesignError(f"{option} = {text!r}: expected {count} comma-separated poles, got {len(parts)}")
    out = []
    for s in parts:
        try:
            out.append(complex(s.replace(" ", "")))
        except ValueError:
            raise DesignError(f"{option} = {text!r}: {s!r} is not a number") from None
    check_open_lhp(out, option)
    return out


def _fmt(z) -> str:
    z = complex(z)
    return f"{z.real:.6g}" if abs(z.imag) <= 1e-12 * max(1.0, abs(z)) else f"{z.real:.6g}{z.imag:+.6g}j"


def run(args) -> int:
    from ..linear.design import design_estimator, design_joint, require_margin

    lam = _number(args.lam, "--lambda")
    margin = None if args.margin is None else _number(args.margin, "--margin")
    if margin is not None and not (margin >= 0 and margin < float("inf")):
        raise DesignError(f"--margin = {margin:g}: must be a finite number >= 0 (1/s)")
    eta0 = _number(args.eta0, "--eta0") if args.eta0 is not None else (margin if margin is not None else 0.1)
    D, b = _number(args.D, "--D"), _number(args.b, "--b")
    if args.observer_poles is not None:
        if args.tf is None:
            raise DesignError("--tf is required with --observer-poles (the UDE time constant t_f, s)")
        tf = _number(args.tf, "--tf")
        poles = parse_poles(args.observer_poles, "--observer-poles", 2)
        d = design_joint(poles, lam=lam, tf=tf, eta0=eta0, D=D, b=b)
        if margin is not None:
            require_margin(d, margin)
        doc = {"form": "observer-poles", **d.to_dict()}
        parts = [d]
    else:
        if args.tf is not None:
            raise DesignError("--tf is computed from --estimator-poles; do not give it")
        poles = parse_poles(args.estimator_poles, "--estimator-poles", 3)
        e = design_estimator(poles, lam=lam, eta0=eta0, D=D, b=b)
        if margin is not None:
            require_margin(e.joint, margin)
        doc = {"form": "estimator-poles", **e.joint.to_dict(), **e.to_dict()}
        parts = [e, e.joint]
    if args.json:
        print_json(doc)
        return 0

    def get(name):        # the design's value as the document holds it (the estimator's over its joint's)
        return next(getattr(x, name) for x in parts if hasattr(x, name))

    print(f"Design ({doc['form']}): lambda = {get('lam'):g} 1/s, t_f = {get('tf'):.6g} s, eta0 = {get('eta0'):g}, "
          f"D = {get('D'):g} (k <= {get('k_max'):g} rad/s^2), b = {get('b'):g}")
    K, L = get("K"), get("L")
    print(f"  K = [{K[0]:.6g}, {K[1]:.6g}]   (Eq. 31)")
    print(f"  L = [beta1 {L[0]:.6g}, beta2 {L[1]:.6g}]   (Eq. 29), "
          f"observer poles {', '.join(_fmt(z) for z in get('observer_poles'))}")
    poles = get("poles")
    rows = [(i + 1, _fmt(a), _fmt(c), _fmt(l)) for i, (a, c, l) in
            enumerate(zip(poles, get("implemented"), get("implemented_linearised")))]
    print_table(["#", "Eq. (38)-(39)", "as implemented", "eta0 s linearised"], rows)
    print(f"  stability margin with eta0 s linearised: {get('margin'):.6g} 1/s")
    if any(abs(complex(z)) <= 1e-9 * max(1.0, abs(complex(poles[0]))) for z in poles):
        print("  note: K = [0, lam/b] leaves an eigenvalue at 0 (marginal); the switching term moves it to ~ -eta0")
    return 0
