"""``udesmc blocks``: the nonlinear loop as python-control blocks and its connection table."""

from __future__ import annotations

from ._common import add_common, print_json

__all__ = ["register", "run"]

DESIGNS = ("smc", "pd-ude", "smc-ude")


def register(sub) -> None:
    p = sub.add_parser("blocks", help="the closed loop of Figure 2 as python-control blocks: blocks and connections")
    add_common(p, params=True, gains=False, scenario=True)
    p.add_argument("--design", choices=DESIGNS, default="smc-ude",
                   help="which of the paper's controllers the loop runs (default: smc-ude, Table 2)")
    p.add_argument("--estimator", choices=("split", "combined"), default="split",
                   help="observer and UDE as two blocks (default) or as the estimator's one linear system")
    p.set_defaults(func=run)


def describe(robot=None, scenario=None, design: str = "smc-ude", estimator: str = "split") -> dict:
    """What ``udesmc blocks`` prints: the loop's blocks and connections (library data only)."""
    from ..blocks import closed_loop, connection_rows
    from ..sim.scenario import prepare

    setup = prepare(scenario, robot)
    loop = closed_loop(setup=setup, design=design, estimator=estimator)
    return {"scenario": setup.scenario.source, "design": design, "estimator": estimator, "name": loop.name,
            "states": loop.nstates, "inputs": list(loop.input_labels), "outputs": list(loop.output_labels),
            "blocks": [{"name": s.name, "kind": type(s).__name__, "states": s.nstates, "inputs": s.ninputs,
                        "outputs": s.noutputs, "dt": s.dt} for s in loop.syslist],
            "connections": [r.to_dict() for r in connection_rows(loop)]}


def run(args) -> int:
    from ..config import load_scenario
    from ..model import load

    doc = describe(load(args.params), load_scenario(args.scenario), args.design, args.estimator)
    if args.json:
        print_json(doc)
        return 0
    print(f"{doc['name']}: {doc['design']} on {doc['scenario']}, {doc['states']} states, "
          f"inputs {', '.join(doc['inputs'])}")
    print("\nblocks")
    _print_rows(["block", "kind", "states", "inputs", "outputs"],
                [[b["name"], b["kind"], b["states"], b["inputs"], b["outputs"]] for b in doc["blocks"]])
    print("\nconnections")
    _print_rows(["signal", "from", "to"], [[c["signal"], c["source"], c["destination"]] for c in doc["connections"]])
    return 0


def _print_rows(headers, rows) -> None:
    """A left-aligned text table, each column as wide as its widest cell."""
    cells = [[str(h) for h in headers]] + [[str(v) for v in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
