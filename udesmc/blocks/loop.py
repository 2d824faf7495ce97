"""The nonlinear closed loop of the paper's Figure 2 joined by ``control.interconnect``.

:func:`closed_loop` builds the loop the engine's continuous mode would run (the
estimator in continuous time): reference -> law (Eq. 22) -> Eq. (11) -> actuator
(saturation, load torque) -> plant (Eq. 1-6, 40), with the observer (Eq. 29) and the UDE
(Eq. 14-18) in the feedback path of the controllers that have them. The blocks are
those of :mod:`udesmc.blocks.systems`; their signals carry the same names, so the
interconnection is implicit (by name) and ``sys.connection_table(show_names=True)``
describes it. :func:`connection_rows` gives the same table as data (grouped vector
signals) for any ``InterconnectedSystem``, and :func:`diagram_plot` draws the block
diagram from the system's own subsystems and connection map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..util import PlotResult, ToDict
from .systems import (actuator_block, estimator_block, law_block, observer_block, plant_block, reference_block,
                      torque_block, ude_block, vector)

__all__ = ["closed_loop", "loop_setup", "make_design", "pick_design", "connection_rows", "Connection", "diagram_plot",
           "diagram_layout", "DiagramLayout",
           "equilibrium_state", "ESTIMATORS"]

#: how the estimator appears in the loop: the observer and the UDE as two blocks, or one block
ESTIMATORS = ("split", "combined")


def loop_setup(robot=None, scenario=None, setup=None):
    """The :class:`~udesmc.sim.scenario.ScenarioSetup` a loop is built on (robot and scenario default to the
    embedded paper configuration).

    Parameters
    ----------
    robot : SpaceRobot, optional
        The nominal robot; default the packaged dual arm.
    scenario : udesmc.config.Scenario, optional
        The scenario; default the paper's.
    setup : ScenarioSetup, optional
        A prepared set-up, returned as it is (`robot` and `scenario` are then ignored).

    Returns
    -------
    ScenarioSetup
    """
    if setup is not None:
        return setup
    from ..sim.scenario import prepare

    return prepare(scenario, robot)


def make_design(design, setup):
    """The controller a loop runs: the one place where a design becomes a controller object.

    Parameters
    ----------
    design : Controller, Design, str, Path or None
        A controller of :mod:`udesmc.control` (used as given); a :class:`udesmc.config.Design`
        (built as ``udesmc simulate --design`` builds it: its nominal model on the set-up's robot,
        sampled at the scenario's T_s); the path of a design file (its first ``smc-ude`` design,
        else its first design); one of ``"smc"``, ``"pd-ude"``, ``"smc-ude"`` (the paper's gains of
        ``udesmc.config.load_gains()`` with the set-up's nominal b, as
        :func:`udesmc.sim.engine.paper_controllers` builds them); None: ``"smc-ude"``.
    setup : ScenarioSetup
        The set-up whose robot, nominal b and sample time the design takes.

    Returns
    -------
    udesmc.control.Controller

    Raises
    ------
    ConfigError
        For an unknown name, an unreadable or invalid design file (naming it), a design for another
        joint count, or an object that is not a controller.
    """
    return _loop_design(design, setup)[0]


def _loop_design(design, setup):
    """(controller, estimator torque signal) of a loop: ``"tau_sat"`` or ``"tau_cmd"``, from the design's
    structure for a design (file), else from the scenario's options."""
    from pathlib import Path

    from ..config.design import KINDS, Design, load_designs

    if design is None:
        design = "smc-ude"
    if isinstance(design, Path) or (isinstance(design, str) and design not in KINDS
                                    and (design.endswith(".toml") or Path(design).exists())):
        found = load_designs(design, setup.n_joints)
        design = next((d for d in found if d.kind == "smc-ude"), found[0])
    opts = setup.scenario.structure
    signal = {"saturated": "tau_sat", "commanded": "tau_cmd"}
    if isinstance(design, Design):
        from ..sim.design import prepared

        st = design.structure
        for key in ("reference_window", "reference_start"):
            if getattr(st, key) > 0.0:
                raise ConfigError(design.source, f"structure.{key}", getattr(st, key),
                                  f"design {design.name!r}: shaped references run in the sampled loop only "
                                  "(udesmc simulate), not in the block diagram")
        return prepared(design, setup).controller, signal[st.estimator_feed]
    feed = signal[opts.estimator_feed]
    if isinstance(design, str):
        from ..config import load_gains
        from ..sim.engine import paper_controllers

        if design not in KINDS:
            raise ConfigError("", "design", design, f"must be one of {', '.join(KINDS)}, a design "
                              "file (.toml), a Design or a controller of udesmc.control")
        return paper_controllers(load_gains(), setup.nominal_input, setup.sample_time, [design], opts.hold)[0], feed
    if not (hasattr(design, "law_gains") and hasattr(design, "torque_matrix")):
        raise ConfigError("", "design", design, "must be a controller of udesmc.control, a Design, a design "
                          "file or a paper controller name (smc, pd-ude, smc-ude)")
    if design.n_joints != setup.n_joints:
        raise ConfigError("", "design", design.name,
                          f"has {design.n_joints} joints, the robot {setup.n_joints}")
    return design, feed


def pick_design(designs, kind: str | None = "smc-ude"):
    """The design a loop runs: the first of `kind` (one with torque allocation only if no other has it).

    Parameters
    ----------
    designs : sequence of Design
    kind : {"smc", "pd-ude", "smc-ude"} or None
        None: the first SMC + UDE, else the first PD + UDE, else the first SMC, preferring designs
        without torque allocation (which has no block) over every kind, and designs on the
        references as they are (a ``reference_window`` runs in the sampled loop only).

    Returns
    -------
    Design

    Raises
    ------
    ConfigError
        If no design is of that kind (naming ``--controller``), or there is no design.
    """
    order = [kind] if kind is not None else ["smc-ude", "pd-ude", "smc"]
    of_kind = [d for k in order for d in designs if d.kind == k]
    if not of_kind:
        raise ConfigError("", "--controller", kind, "no design of this kind is given "
                          f"(designs: {', '.join(d.name for d in designs) or 'none'})")
    of_kind = [d for d in of_kind if d.structure.reference_window == d.structure.reference_start == 0.0] or of_kind
    return next((d for d in of_kind if d.structure.torque != "allocate"), of_kind[0])


def closed_loop(robot=None, design=None, scenario=None, *, setup=None, estimator: str = "split",
                name: str = "closed_loop"):
    """The nonlinear closed loop as a ``control.InterconnectedSystem``.

    Parameters
    ----------
    robot : SpaceRobot, optional
        Nominal robot (default ``udesmc.model.load()``); the loop's plant is the scenario's true plant.
    design : Controller, Design, str or Path, optional
        See :func:`make_design` (default the paper's SMC + UDE); a design file or a Design runs as
        ``udesmc simulate --design`` runs it.
    scenario : Scenario, optional
        Default the paper's (``udesmc/data/paper_scenario.toml``).
    setup : ScenarioSetup, optional
        A prepared set-up instead of `robot` and `scenario` (e.g. the decoupled model of
        :func:`udesmc.sim.decoupled.decoupled_setup`, or one without Eq. 40).
    estimator : {"split", "combined"}
        The observer and the UDE as two blocks (Figure 2) or as the estimator's one linear system.
    name : str

    Returns
    -------
    control.InterconnectedSystem
        Input ``wrench[0..2]`` (the base wrench, zero in the paper: the robot floats freely);
        outputs ``theta[i]`` (rad), ``theta_dot[i]`` (rad/s), ``tau_cmd[i]``, ``tau_sat[i]`` (N m)
        and, with a UDE, ``x_hat2[i]`` (rad/s) and ``d_hat[i]`` (rad/s^2). States: the plant's
        (q, qd), then the estimator's. The estimators take the torque the design's structure says
        (a Design or design file) or else the scenario's (``controller.estimator_torque``; the
        saturated one with ``anti_windup``).

    Raises
    ------
    ConfigError
        For an unknown `estimator` or an unusable design.

    Examples
    --------
    >>> from udesmc.blocks import closed_loop
    >>> sys = closed_loop(design="smc")
    >>> [s.name for s in sys.syslist]
    ['plant', 'actuator', 'torque', 'law', 'reference']
    >>> sys.nstates, sys.ninputs
    (18, 3)
    """
    import control as ct

    if estimator not in ESTIMATORS:
        raise ConfigError("", "estimator", estimator, f"must be one of {', '.join(ESTIMATORS)}")
    setup = loop_setup(robot, scenario, setup)
    ctrl, tau_est = _loop_design(design, setup)
    robot_true = setup.true_robot
    K = setup.n_joints
    blocks = [plant_block(robot_true, setup.perturbation),
              actuator_block(K, setup.saturation, setup.load_torque)]
    has_ude = ctrl.estimator is not None
    if has_ude:
        if estimator == "split":
            blocks += [observer_block(ctrl, tau_est), ude_block(ctrl, tau_est)]
        else:
            blocks.append(estimator_block(ctrl, None, tau_est))
    blocks += [torque_block(ctrl), law_block(ctrl, "x_hat2" if has_ude else "theta_dot"),
               reference_block(setup.scenario.reference)]
    outputs = vector("theta", K) + vector("theta_dot", K) + vector("tau_cmd", K) + vector("tau_sat", K)
    if has_ude:
        outputs += vector("x_hat2", K) + vector("d_hat", K)
    nb = robot_true.n_dof - K
    return ct.interconnect(blocks, inputs=vector("wrench", nb), outputs=outputs, check_unused=False, name=name)


@dataclass(frozen=True)
class Connection(ToDict):
    """One row of a connection table: a vector signal from one block's outputs to another's inputs.

    Attributes
    ----------
    signal : str
        The signal as the destination names it, with its index range (``"theta[0:6]"``).
    source : str
        ``"<block>.<output>[range]"`` or ``"input"`` (an input of the interconnected system).
    destination : str
        ``"<block>.<input>[range]"``.
    """

    signal: str
    source: str
    destination: str

    def _dict_fields(self) -> dict:
        """Plain-data form.

        Returns
        -------
        dict
            ``signal``, ``source``, ``destination``.
        """
        return {"signal": self.signal, "source": self.source, "destination": self.destination}


def _split_label(label: str) -> tuple[str, int | None]:
    if label.endswith("]") and "[" in label:
        base, idx = label[:-1].split("[", 1)
        if idx.isdigit():
            return base, int(idx)
    return label, None


def _ranges(items):
    """Group (label, ...) sequences into 'base[a:b]' spans of consecutive indices."""
    out = []
    for base, idx in items:
        if out and idx is not None and out[-1][0] == base and out[-1][2] == idx - 1:
            out[-1][2] = idx
        else:
            out.append([base, idx, idx])
    return [b if i is None else (f"{b}[{i}]" if i == j else f"{b}[{i}:{j + 1}]") for b, i, j in out]


def _signal_maps(sys):
    """(input owners, output owners): per row of connect_map its (block, label), per column its (block, label)."""
    ins, outs = [], []
    for s in sys.syslist:
        ins += [(s.name, lab) for lab in s.input_labels]
        outs += [(s.name, lab) for lab in s.output_labels]
    return ins, outs


def connection_rows(sys) -> list[Connection]:
    """The connections of an ``InterconnectedSystem`` read from its connection and input maps.

    Consecutive scalar signals between the same two blocks are grouped into one row
    (``plant.theta[0:6] -> law.theta[0:6]``). Works for implicitly and explicitly connected systems.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The interconnection (e.g. :func:`closed_loop`).

    Returns
    -------
    list of Connection
        One row per (source block, destination block, signal) group, in the order of the inputs.
    """
    ins, outs = _signal_maps(sys)
    cm = np.asarray(sys.connect_map)
    im = np.asarray(sys.input_map)
    groups: dict = {}
    order = []
    for i, (dst_sys, dst_lab) in enumerate(ins):
        srcs = [("output", j) for j in np.flatnonzero(cm[i])] + [("input", j) for j in np.flatnonzero(im[i])]
        for kind, j in srcs:
            if kind == "output":
                src_sys, src_lab = outs[j]
            else:
                src_sys, src_lab = "input", sys.input_labels[j]
            sb, si = _split_label(src_lab)
            db, di = _split_label(dst_lab)
            key = (src_sys, sb, dst_sys, db)
            if key not in groups:
                groups[key] = []
                order.append(key)
            groups[key].append((si, di))
    rows = []
    for key in order:
        src_sys, sb, dst_sys, db = key
        pairs = groups[key]
        src = _ranges([(sb, a) for a, _ in pairs])
        dst = _ranges([(db, b) for _, b in pairs])
        for s, d in zip(src, dst) if len(src) == len(dst) else [(", ".join(src), ", ".join(dst))]:
            rows.append(Connection(signal=d, source="input" if src_sys == "input" else f"{src_sys}.{s}",
                                   destination=f"{dst_sys}.{d}"))
    return rows


def _edges(sys):
    """{(source block, destination block): [signal bases]} of the connection map (inputs as 'input')."""
    edges: dict = {}
    for row in connection_rows(sys):
        src = "input" if row.source == "input" else row.source.split(".", 1)[0]
        dst = row.destination.split(".", 1)[0]
        base = row.signal.split("[", 1)[0]
        edges.setdefault((src, dst), [])
        if base not in edges[(src, dst)]:
            edges[(src, dst)].append(base)
    return edges


def _layers(names, edges):
    """Columns of a left-to-right layout: sources first, each block one column right of its first feeder."""
    feeders = {n: [s for (s, d) in edges if d == n and s in names and s != n] for n in names}
    col = {}
    start = [n for n in names if not feeders[n]] or [names[-1]]
    frontier = list(start)
    for n in frontier:
        col[n] = 0
    while frontier:                      # breadth-first along the signal flow; feedback edges do not move a block
        nxt = []
        for n in frontier:
            for (s, d) in edges:
                if s == n and d in names and d not in col:
                    col[d] = col[n] + 1
                    nxt.append(d)
        frontier = nxt
    for n in names:
        col.setdefault(n, 0)
    return col


#: Box size and spacing of the block diagram (data units).
_W, _H, _DX, _FB_Y = 2.2, 1.0, 3.4, -2.9


@dataclass(frozen=True)
class DiagramLayout(ToDict):
    """Where :func:`diagram_plot` draws each block and signal: the standard feedback layout.

    The forward path runs left to right along one row (the first block of each column of the
    signal flow); the other blocks (the estimators) sit on a row below, nearest the plant first, right
    to left; each signal is an orthogonal polyline: straight between neighbours, down and across
    between the rows, and around below everything for a path that runs back along the forward row.

    Attributes
    ----------
    boxes : dict
        {block: (x centre, y centre)}; every box is ``BOX_W`` x ``BOX_H``.
    routes : list of tuple
        (source, destination, label, points): `points` an (m, 2) array, the last point the arrow head.
    """

    boxes: dict
    routes: list

    def crossings(self) -> int:
        """How many pairs of routes cross (touching at a shared end or running along each other do not count).

        Returns
        -------
        int
        """
        segs = [(k, a, b) for k, (_, _, _, p) in enumerate(self.routes) for a, b in zip(p[:-1], p[1:])]
        n = 0
        for i in range(len(segs)):
            for j in range(i + 1, len(segs)):
                if segs[i][0] != segs[j][0] and _cross(segs[i][1:], segs[j][1:]):
                    n += 1
        return n

    def through_boxes(self) -> list:
        """(route index, block) where a route's segment passes through the inside of a box other than its ends'.

        Returns
        -------
        list of tuple
        """
        out = []
        for k, (src, dst, _, p) in enumerate(self.routes):
            for name, (cx, cy) in self.boxes.items():
                if name in (src, dst):
                    continue
                for a, b in zip(p[:-1], p[1:]):
                    if _segment_in_box(a, b, cx, cy):
                        out.append((k, name))
                        break
        return out


BOX_W, BOX_H = _W, _H


def _cross(s, t) -> bool:
    """Whether an axis-parallel segment s crosses t at a point inside both (a T at an end does not count)."""
    (a, b), (c, d) = s, t
    sh, th = abs(a[1] - b[1]) < 1e-9, abs(c[1] - d[1]) < 1e-9
    if sh == th:
        return False
    h, v = ((a, b), (c, d)) if sh else ((c, d), (a, b))
    y, x = h[0][1], v[0][0]
    x0, x1 = sorted((h[0][0], h[1][0]))
    y0, y1 = sorted((v[0][1], v[1][1]))
    return x0 + 1e-6 < x < x1 - 1e-6 and y0 + 1e-6 < y < y1 - 1e-6


def _segment_in_box(a, b, cx, cy) -> bool:
    x0, x1 = sorted((a[0], b[0]))
    y0, y1 = sorted((a[1], b[1]))
    return x0 < cx + _W / 2 - 1e-6 and x1 > cx - _W / 2 + 1e-6 and y0 < cy + _H / 2 - 1e-6 and y1 > cy - _H / 2 + 1e-6


def diagram_layout(sys) -> DiagramLayout:
    """The standard feedback layout of an ``InterconnectedSystem`` (see :class:`DiagramLayout`).

    Parameters
    ----------
    sys : control.InterconnectedSystem

    Returns
    -------
    DiagramLayout
    """
    names = [s.name for s in sys.syslist]
    edges = _edges(sys)
    col = _layers(names, edges)
    chain, rest = [], []
    for c in sorted(set(col.values())):
        here = [n for n in names if col[n] == c]
        # the forward block of a column is the one the forward path feeds (the plant before the estimators)
        here.sort(key=lambda n: not any(d == n and s in chain for (s, d) in edges))
        chain.append(here[0])
        rest += here[1:]
    box = {n: (i * _DX, 0.0) for i, n in enumerate(chain)}
    # the estimators: nearest the plant first, each under the gap between two forward blocks, right to left
    order = []
    frontier = [chain[-1]]
    while frontier and len(order) < len(rest):
        nxt = [d for (s, d) in edges if s in frontier and d in rest and d not in order]
        nxt += [s for (s, d) in edges if d in frontier and s in rest and s not in order and s not in nxt]
        if not nxt:
            nxt = [n for n in rest if n not in order][:1]
        for n in nxt:
            if n not in order:
                order.append(n)
        frontier = nxt
    for k, n in enumerate(order):
        right = max(len(chain) - 1 - 2 * k, 1)
        box[n] = ((box[chain[right - 1]][0] + box[chain[right]][0]) / 2, _FB_Y)
    routes = []
    fb = set(order)
    outer = []                                                                     # around below everything
    side_in: dict = {}                                                             # entries on a box's right side
    for (src, dst), bases in sorted(edges.items(), key=lambda e: (e[0][0] != "input", e[0])):
        label = ", ".join(bases)
        if src == "input":
            x, y = box[dst]
            routes.append((src, dst, f"{label} (input)", np.array([[x, y + _H / 2 + 1.3], [x, y + _H / 2]])))
            continue
        (x0, y0), (x1, y1) = box[src], box[dst]
        if src in chain and dst in chain and x1 > x0 and abs(x1 - x0 - _DX) < 1e-9:      # neighbours
            label = "\n".join(bases) if len(label) > 14 else label            # a short line: a label per signal
            routes.append((src, dst, label, np.array([[x0 + _W / 2, 0.0], [x1 - _W / 2, 0.0]])))
            continue
        if src in fb and dst in fb:                                                    # along the estimator row
            if x1 < x0:
                routes.append((src, dst, label, np.array([[x0 - _W / 2, _FB_Y + 0.05], [x1 + _W / 2, _FB_Y + 0.05]])))
            else:
                routes.append((src, dst, label, np.array([[x0 + _W / 2, _FB_Y - 0.3], [x1 - _W / 2, _FB_Y - 0.3]])))
            continue
        lo, hi = max(x0, x1) - _W / 2 + 0.15, min(x0, x1) + _W / 2 - 0.15
        if (src in fb) != (dst in fb) and lo <= hi:                                     # one above the other
            x = (lo + hi) / 2
            ys, yd = (y0 - _H / 2, y1 + _H / 2) if y0 > y1 else (y0 + _H / 2, y1 - _H / 2)
            routes.append((src, dst, label, np.array([[x, ys], [x, yd]])))
            continue
        if src in chain and dst in fb and x1 < x0:                  # down, then into the block's right side
            k = side_in.setdefault(dst, 0)
            side_in[dst] = k + 1
            y = _FB_Y + 0.38 - 0.12 * k
            x = x0 - _W / 2 + 0.35 + 0.3 * k
            routes.append((src, dst, label, np.array([[x, y0 - _H / 2], [x, y], [x1 + _W / 2, y]])))
            continue
        outer.append((src, dst, label))
    # the paths that run back along the forward row: nested, the longest outermost
    outer.sort(key=lambda e: -abs(box[e[0]][0] - box[e[1]][0]))
    n_out = len(outer)
    for i, (src, dst, label) in enumerate(outer):
        (x0, y0), (x1, y1) = box[src], box[dst]
        below = (_FB_Y if order else 0.0) - _H / 2 - 0.55           # under the estimators' row, if there is one
        y = below - 0.4 * (n_out - 1 - i)
        xd = x1 - _W / 2 + 0.25 + 0.3 * i
        if src in chain:                          # picked off at the right of the source, as a measured output
            xs = x0 + _W / 2 + 0.4 + 0.3 * (n_out - 1 - i)
            pts = [[x0 + _W / 2, y0], [xs, y0], [xs, y], [xd, y], [xd, y1 - _H / 2]]
        else:
            xs = x0 + _W / 2 - 0.25 - 0.3 * i      # the outer the path, the further right it leaves
            pts = [[xs, y0 - _H / 2], [xs, y], [xd, y], [xd, y1 - _H / 2]]
        routes.append((src, dst, label, np.array(pts, dtype=float)))
    return DiagramLayout(box, routes)


def diagram_plot(sys, title: str | None = None):
    """The block diagram of an ``InterconnectedSystem``, drawn from its subsystems and connection map.

    Each subsystem is a box labelled with its name, kind (states, static) and signal counts;
    each arrow is one (source block, destination block) pair of :func:`connection_rows`,
    labelled with the signal names it carries, in the standard feedback layout of
    :func:`diagram_layout`: the forward path left to right, the estimators on a row below, the
    paths back below everything, orthogonal lines, labels beside the lines.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The interconnection to draw (e.g. from :func:`closed_loop`).
    title : str, optional
        Figure title; default: the system's name, block and state counts.

    Returns
    -------
    udesmc.util.PlotResult
        One axis (no ticks) holding the boxes and arrows.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyBboxPatch

    lay = diagram_layout(sys)
    xs = [x for x, _ in lay.boxes.values()] + [p[0] for *_, pts in lay.routes for p in pts]
    ys = [y for _, y in lay.boxes.values()] + [p[1] for *_, pts in lay.routes for p in pts]
    width, height = max(xs) - min(xs) + 3.0, max(ys) - min(ys) + 2.0
    fig = Figure(figsize=(min(16.0, 0.75 * width + 1.0), 0.75 * height + 1.2))
    ax = fig.subplots()
    for s in sys.syslist:
        x, y = lay.boxes[s.name]
        ax.add_patch(FancyBboxPatch((x - _W / 2, y - _H / 2), _W, _H, boxstyle="round,pad=0.05", fc="#eef3fb",
                                    ec="#2b4c7e", lw=1.2, zorder=3))
        kind = f"{s.nstates} states" if s.nstates else "static"
        dt = "" if not s.dt else f", dt = {s.dt:g} s"
        ax.text(x, y + 0.17, s.name, ha="center", va="center", fontsize=10, weight="bold", zorder=4)
        ax.text(x, y - 0.22, f"{kind}{dt}\n{s.ninputs} in / {s.noutputs} out", ha="center", va="center",
                fontsize=7, zorder=4)
    for src, dst, label, pts in lay.routes:
        back = src in lay.boxes and dst in lay.boxes and (lay.boxes[dst][1] < 0 or lay.boxes[src][1] < 0
                                                         or lay.boxes[dst][0] < lay.boxes[src][0])
        color = "#c0392b" if back else "#34495e"
        ax.plot(pts[:-1, 0], pts[:-1, 1], color=color, lw=1.0, zorder=2, solid_capstyle="butt")
        ax.annotate("", xy=tuple(pts[-1]), xytext=tuple(pts[-2]), zorder=2,
                    arrowprops=dict(arrowstyle="-|>", lw=1.0, color=color, shrinkA=0, shrinkB=0))
        seg = int(np.argmax(np.abs(np.diff(pts, axis=0)).sum(axis=1)))          # beside the longest segment
        (ax_, ay), (bx, by) = pts[seg], pts[seg + 1]
        if abs(ay - by) < 1e-9:
            ax.text((ax_ + bx) / 2, ay + 0.08, label, ha="center", va="bottom", fontsize=6.5, color=color, zorder=5)
        else:
            ax.text(ax_ + 0.08, (ay + by) / 2, label, ha="left", va="center", fontsize=6.5, color=color, zorder=5)
    ax.set_xlim(min(xs) - 1.5, max(xs) + 1.5)
    ax.set_ylim(min(ys) - 0.8, max(ys) + 1.0)
    ax.set_aspect("equal")
    ax.axis("off")
    ax.set_title(title or f"{sys.name}: {len(lay.boxes)} blocks, {sys.nstates} states (red: paths back)", fontsize=10)
    fig.tight_layout()
    return PlotResult(fig)


def equilibrium_state(sys, setup, controller, joint_angles) -> np.ndarray:
    """The state of :func:`closed_loop` at rest at `joint_angles` (K,) (rad) with the references held there.

    Plant at q = (base at the origin, `joint_angles`), qd = 0; observer x_hat1 = theta, x_hat2 = 0;
    the UDE holding the load torque: tau_cmd = -load (inside the limit), so d_hat = -M^-1 tau_cmd
    (Eq. 11 with v = 0) and z = x_hat2 - t_f d_hat. Use with the reference block's
    ``freeze_time`` at the instant of `joint_angles` and without Eq. (40) (which has no rest point).

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The loop of :func:`closed_loop` (its state labels locate each block's states).
    setup : ScenarioSetup
        The set-up it was built on (the load torque).
    controller : udesmc.control.Controller
        The loop's controller (its torque matrix and t_f).
    joint_angles : array_like (K,)
        The configuration (rad).

    Returns
    -------
    ndarray (n_states,)
        The loop's state vector.
    """
    K = setup.n_joints
    th = np.asarray(joint_angles, dtype=float)
    x = np.zeros(sys.nstates)
    labels = list(sys.state_labels)

    def put(block, base, values):
        for i in range(K):
            x[labels.index(f"{block}_{base}[{i}]")] = values[i]

    put("plant", "theta", th)
    if controller.estimator is not None:
        d_hat = np.linalg.solve(np.asarray(controller.torque_matrix(), dtype=float), setup.load_torque)
        blk = "observer" if any(lab.startswith("observer_") for lab in labels) else "estimator"
        put(blk, "x_hat1", th)
        put("ude" if blk == "observer" else blk, "z", -controller.estimator.tf * d_hat)
    return x


def plot_diagram(sys, title: str | None = None):
    """Deprecated: :func:`diagram_plot` (plots are named as python-control's, ``<thing>_plot``).

    Parameters
    ----------
    sys : control.InterconnectedSystem
    title : str, optional

    Returns
    -------
    udesmc.util.PlotResult
    """
    import warnings

    warnings.warn("plot_diagram() is deprecated; use diagram_plot()", DeprecationWarning, stacklevel=2)
    return diagram_plot(sys, title)
