"""``udesmc blocks``: the nonlinear loop as python-control blocks and its connection table."""

from __future__ import annotations

from ..config.design import KINDS
from ._common import add_common, print_json

__all__ = ["register", "run", "describe"]


def register(sub) -> None:
    p = sub.add_parser("blocks", help="the closed loop of Figure 2 as python-control blocks: blocks and connections")
    add_common(p, params=True, gains=True, scenario=True, designs=True)
    p.add_argument("--controller", choices=KINDS, default="smc-ude",
                   help="the loop runs the first design of this kind (default: smc-ude; of the paper's Tables 2-4 "
                        "for the paper's robot, of the derived designs for any other robot, or of --design)")
    p.add_argument("--estimator", choices=("split", "combined"), default="split",
                   help="observer and UDE as two blocks (default) or as the estimator's one linear system")
    p.set_defaults(func=run)


def describe(cfg, kind: str = "smc-ude", estimator: str = "split") -> dict:
    """What ``udesmc blocks`` prints: the loop's blocks and connections (library data only).

    Parameters
    ----------
    cfg : Configuration
        Robot, scenario and designs (:func:`udesmc.studies.defaults.configuration`).
    kind : str
        Which design runs (:func:`udesmc.blocks.pick_design`).
    estimator : {"split", "combined"}

    Returns
    -------
    dict
    """
    from ..blocks import closed_loop, connection_rows, pick_design
    from ..model.summary import display_source
    from ..sim.scenario import prepare

    design = pick_design(cfg.designs, kind)
    setup = prepare(cfg.scenario, cfg.robot)
    loop = closed_loop(setup=setup, design=design, estimator=estimator)
    return {"robot": display_source(cfg.robot.params.source), "scenario": display_source(cfg.scenario.source),
            "design": design.name, "design_source": display_source(design.source), "kind": design.kind,
            "estimator": estimator, "name": loop.name,
            "states": loop.nstates, "inputs": list(loop.input_labels), "outputs": list(loop.output_labels),
            "blocks": [{"name": s.name, "kind": type(s).__name__, "states": s.nstates, "inputs": s.ninputs,
                        "outputs": s.noutputs, "dt": s.dt} for s in loop.syslist],
            "connections": [r.to_dict() for r in connection_rows(loop)]}


def run(args) -> int:
    from ._common import resolve

    doc = describe(resolve(args), args.controller, args.estimator)
    if args.json:
        print_json(doc)
        return 0
    print(f"{doc['name']}: design {doc['design']} ({doc['kind']}, {doc['design_source']}) on {doc['robot']}, "
          f"scenario {doc['scenario']}; {doc['states']} states, inputs {', '.join(doc['inputs'])}")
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
