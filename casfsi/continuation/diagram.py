"""Automatic bifurcation diagrams: a branch, every branch switched from its special points,
recursively, as one tree (:class:`BifurcationDiagram`).

:func:`diagram` follows the root branch — forced periodic orbits by
:func:`periodic.frequency_response` (a forced system), equilibria by
:class:`equilibria.EquilibriumProblem` (an unforced one) — then calls
:func:`switching.switch` at every special point of the kinds asked (default BP and PD; add
TR for the quasi-periodic tori, HB for the periodic orbits born at Hopf points of
equilibria) and recurses on each new branch down to ``depth`` switchings. A BP gives both
halves of the other branch. A switched branch re-detects the point it started from: those
re-detections (any kind within ``tol`` of the start parameter) are neither switched again nor
listed twice in :meth:`BifurcationDiagram.summary`. Tori are leaves.

One file (``.npz``) holds the tree: each branch encoded by the codec of
:mod:`casfsi.continuation.branch` (lossless, as ``Branch.save``), tori by their own JSON
(``TorusBranch.save``), written atomically (:mod:`casfsi.atomic`).

    >>> # from casfsi.continuation.diagram import diagram
    >>> # d = diagram(system, "Omega", (1.6, 0.4), depth=3, x_rest=[1.0, 0.0], ntst=30)
    >>> # d.save("twin_well_diagram.npz"); d.summary()["special_points"]
"""
from __future__ import annotations

import dataclasses
import json
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from .branch import Branch, PointKind, decode, encode, json_clean
from .core import ContinuationSettings, continue_branch

__all__ = ["BifurcationDiagram", "DiagramNode", "diagram"]

#: kinds switched by default (TR tori are slow: a CVODES-mapped circle per step)
DEFAULT_KINDS = ("BP", "PD")
#: the kinds of special point a diagram can switch at
SWITCHABLE = {"BP", "PD", "TR", "HB"}
_FORMAT = "casfsi.BifurcationDiagram/1"


@dataclass
class DiagramNode:
    """One branch of a diagram.

    Attributes
    ----------
    branch : Branch (or TorusBranch for a torus born at a TR point)
    parent : index of the parent node in ``BifurcationDiagram.nodes`` (None for the root)
    start : SpecialPoint of the parent the branch started from (None for the root)
    start_index : index of ``start`` in the parent's ``special`` list (None for the root)
    depth : number of switchings from the root (0 for the root)
    direction : for a BP switch, the half-branch (+1/−1, see ``core.switch_branch``), else 0
    """
    branch: object
    parent: int | None
    start: object
    start_index: int | None
    depth: int
    direction: int = 0

    @property
    def is_torus(self) -> bool:
        return not isinstance(self.branch, Branch)


@dataclass
class BifurcationDiagram:
    """Tree of branches returned by :func:`diagram`.

    Attributes
    ----------
    nodes : list of DiagramNode, parents before children (node 0 is the root)
    param : continuation parameter name; range : (from, to) of the root run
    depth : the largest number of switchings asked
    kinds : kinds of special points switched at
    tol : parameter tolerance (units of ``param``) for "the same special point"
    failures : list of dicts {parent, kind, param value, message}: switches that raised
    ramp : the amplitude ramp of a frequency response (Branch or None; not a tree node)
    units : unit of ``param`` for axis labels and JSON (e.g. "rad/s", "-")
    """
    nodes: list
    param: str
    range: tuple
    depth: int
    kinds: tuple = DEFAULT_KINDS
    tol: float = 1e-6
    failures: list = field(default_factory=list)
    ramp: object = None
    units: str = "-"

    # ------------------------------------------------------------------ access
    @property
    def branches(self) -> list:
        return [n.branch for n in self.nodes]

    def children(self, index: int) -> list:
        """Indices of the nodes switched from node ``index``."""
        return [i for i, n in enumerate(self.nodes) if n.parent == index]

    # ------------------------------------------------------------------ summary
    def special_points(self) -> list:
        """Every special point once: ``[{kind, value, params, amplitude, status,
        period_multiple, node, depth, seen_on}]`` in tree order (``value``: of ``param``); a point within ``tol`` (parameter units, relative above 1)
        of one already listed with the same kind — or of the start point of the branch it
        lies on (any kind) — is merged into it (its node goes to ``seen_on``)."""
        out = []
        for i, node in enumerate(self.nodes):
            for sp in _specials(node):
                kind, lam = sp["kind"], sp["value"]
                if node.start is not None and self._close(lam, node.start.lam):
                    rec = self._find(out, node.start.kind.value, node.start.lam)
                    if rec is not None:
                        rec["seen_on"].append(i)
                        continue
                rec = self._find(out, kind, lam)
                if rec is not None:
                    rec["seen_on"].append(i)
                    continue
                out.append({**sp, "node": i, "depth": node.depth, "seen_on": []})
        return out

    def _close(self, a, b) -> bool:
        return abs(a - b) <= self.tol * max(1.0, abs(a), abs(b))

    def _find(self, records, kind, lam):
        return next((r for r in records if r["kind"] == kind and self._close(r["value"], lam)),
                    None)

    def summary(self) -> dict:
        """JSON-ready summary: ``{"param", "param_unit", "range", "depth", "kinds", "tol",
        "n_branches", "branches": [{index, parent, depth, family, period_multiple, from,
        direction, status, message, n_points, range}], "special_points": [...] (each once, see
        :meth:`special_points`), "failures"}``."""
        rows = []
        for i, n in enumerate(self.nodes):
            lam = np.atleast_1d(np.asarray(n.branch.lam, float))
            rows.append({"index": i, "parent": n.parent, "depth": n.depth,
                         "family": _family_name(n), "period_multiple": _period_multiple(n),
                         "from": None if n.start is None else
                         {"kind": n.start.kind.value, self.param: float(n.start.lam)},
                         "direction": n.direction, "status": n.branch.status,
                         "message": n.branch.message, "n_points": len(n.branch),
                         "range": [float(lam.min()), float(lam.max())] if lam.size else None})
        return json_clean({"param": self.param, "param_unit": self.units,
                            "range": list(self.range), "depth": self.depth,
                            "kinds": list(self.kinds), "tol": self.tol,
                            "n_branches": len(self.nodes), "branches": rows,
                            "special_points": self.special_points(),
                            "failures": list(self.failures)})

    # ------------------------------------------------------------------ save / load
    def save(self, path) -> Path:
        """Write the whole tree to one ``.npz`` file, atomically; lossless for the branches
        (the codec of ``Branch.save``), tori as their ``TorusBranch.save`` JSON. Live problems
        are not saved (switch from a loaded branch with ``problem=``)."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_name(path.name + ".npz")
        arrays: dict = {}
        nodes = []
        for i, n in enumerate(self.nodes):
            nodes.append({"parent": n.parent, "start_index": n.start_index, "depth": n.depth,
                          "direction": n.direction,
                          **_encode_branch(n.branch, arrays, f"n{i}_")})
        head = {"format": _FORMAT, "param": self.param, "range": list(self.range),
                "depth": self.depth, "kinds": list(self.kinds), "tol": self.tol,
                "failures": json_clean(self.failures), "units": self.units, "nodes": nodes,
                "ramp": None if self.ramp is None else _encode_branch(self.ramp, arrays, "r_")}
        header = np.array(json.dumps(head))
        return atomic_write(path, lambda tmp: np.savez(tmp, __diagram__=header, **arrays),
                            suffix=".tmp.npz")

    @classmethod
    def load(cls, path) -> "BifurcationDiagram":
        """Read a diagram written by :meth:`save`."""
        with np.load(Path(path), allow_pickle=False) as data:
            if "__diagram__" not in data.files:
                raise ValueError(f"{path}: not a saved BifurcationDiagram (no header)")
            head = json.loads(str(data["__diagram__"]))
            arrays = {k: data[k] for k in data.files if k != "__diagram__"}
        if head.get("format") != _FORMAT:
            raise ValueError(f"{path}: unknown diagram format {head.get('format')!r}")
        nodes = []
        for rec in head["nodes"]:
            br = _decode_branch(rec, arrays)
            parent, si = rec["parent"], rec["start_index"]
            start = None if parent is None else nodes[parent].branch.special[si]
            nodes.append(DiagramNode(br, parent, start, si, rec["depth"], rec["direction"]))
        ramp = None if head["ramp"] is None else _decode_branch(head["ramp"], arrays)
        return cls(nodes=nodes, param=head["param"], range=tuple(head["range"]),
                   depth=head["depth"], kinds=tuple(head["kinds"]), tol=head["tol"],
                   failures=head["failures"], ramp=ramp, units=head["units"])

    # ------------------------------------------------------------------ figure
    def plot(self, ax=None, y: str | None = None, y_label: str | None = None,
             y_units: str | None = None, units: dict | None = None):
        """Draw the tree on one Axes: one colour and legend entry per depth, stable solid,
        unstable dashed, special points marked and labelled (``plotting.plot_branch``, labels
        of nearby points kept apart); tori as their amplitude (first-harmonic size of the
        invariant circle). ``y``: an amplitude label (default the first state's) or "norm";
        ``y_units``: its unit in the default vertical label (e.g. "m"; default from ``units``
        {name: unit}, the System's declared units, then the table of :mod:`casfsi.units`).
        The horizontal label is the parameter with the diagram's ``units`` (when given,
        else the table's unit)."""
        import matplotlib.pyplot as plt

        from ..plotting import place_labels, plot_branch, stability_legend
        from ..units import axis_label, display_name, unit_of, units_of
        if ax is None:
            _, ax = plt.subplots(figsize=(6.4, 4.4))
        cycle = plt.rcParams["axes.prop_cycle"].by_key().get("color", ["k"])
        orbits = [n for n in self.nodes if not n.is_torus and len(n.branch)]
        y = y or _first_label(orbits)
        seen = set()
        names, colors = [], []
        for n in orbits:
            names.append(f"depth {n.depth}" if n.depth not in seen else None)
            seen.add(n.depth)
            colors.append(cycle[n.depth % len(cycle)])
        if orbits:
            problem = getattr(orbits[0].branch, "problem", None)
            units = {**units_of(getattr(problem, "system", None)), **(units or {})}
            periodic = _family_name(orbits[0]) == "periodic"
            shown = display_name(y, units)
            default = "‖x‖" if y == "norm" else (f"max |{shown}|" if periodic else f"|{shown}|")
            default += f" ({y_units or unit_of(y, units)})"
            plot_branch([n.branch for n in orbits], y=y, ax=ax, names=names, colors=colors,
                        y_label=y_label or default, units=units)
        for n in self.nodes:
            if n.is_torus and len(n.branch):
                _plot_torus(ax, n, cycle[n.depth % len(cycle)],
                            f"depth {n.depth}" if n.depth not in seen else None)
                seen.add(n.depth)
        given = self.units not in (None, "", "-", "–")
        ax.set_xlabel(f"{display_name(self.param)} ({self.units})" if given
                      else axis_label(self.param, units))
        stability_legend(ax)
        place_labels(ax)
        return ax


# ---------------------------------------------------------------------- the driver
def diagram(system, param: str, range, depth: int = 2, *, kinds=DEFAULT_KINDS,
            settings: ContinuationSettings | None = None, x_rest=None, x0=None,
            params=None, amplitude_param: str = "F", amplitude: float | None = None,
            ntst: int = 40, ncol: int = 4, tol: float = 1e-6, max_branches: int = 50,
            units: str = "-", switch_kwargs: dict | None = None) -> BifurcationDiagram:
    """Bifurcation diagram of ``system`` in ``param`` over ``range``, to ``depth`` switchings.

    Parameters
    ----------
    system : System; forced (``forcing_parameter`` set): periodic orbits from rest by
        :func:`periodic.frequency_response` (``param`` the forcing frequency, or another
        parameter at fixed frequency); unforced: equilibria from ``x0``
    param : continuation parameter name
    range : (from, to), values of ``param`` (units of ``param``); the run goes from → to
    depth : int ≥ 0, switchings from the root (0: the root branch only)
    kinds : special-point kinds switched at, among BP, PD, TR (tori, slow), HB (orbits from
        Hopf points of equilibria)
    settings : ContinuationSettings of every branch (default ds 0.01, ds_max 0.05,
        max_steps 2000); bounds are set to ``range`` and inherited by switched branches
    x_rest : rest state at zero forcing (forced systems; e.g. [1, 0] for the twin well)
    x0 : first guess of the equilibrium at ``range[0]`` (unforced systems; default zeros)
    params : dict or array, the other parameters (default ``system.defaults``)
    amplitude_param, amplitude : forcing amplitude ramped from 0 (forced systems)
    ntst, ncol : collocation mesh of the root orbit branch
    tol : parameter tolerance (relative above |value| 1) identifying a re-detected point
    max_branches : stop switching beyond this many branches (a failure entry says so)
    units : unit of ``param`` (axis labels, JSON)
    switch_kwargs : dict of kind -> keyword arguments of ``switch`` (e.g.
        ``{"TR": {"harmonics": 8}}``, ``{"PD": {"amplitude": 1e-3}}``); a ``"settings"``
        entry replaces ``settings`` for that kind (tori default to the torus run's own,
        ``torus.continue_torus``: the parent's bounds, 100 steps)

    Returns
    -------
    BifurcationDiagram; a switch that raises is recorded in ``failures`` with its message,
    the other branches are kept.
    """
    kinds = _check_inputs(system, param, range, depth, kinds)
    a, b = (float(v) for v in range)
    lo, hi = sorted([a, b])
    settings = settings or ContinuationSettings(ds=0.01, ds_max=0.05, max_steps=2000)
    settings = dataclasses.replace(settings, lam_min=lo, lam_max=hi,
                                   direction=1 if b >= a else -1)
    root, problem, ramp = _root_branch(system, param, a, b, settings, x_rest, x0, params,
                                       amplitude_param, amplitude, ntst, ncol)
    d = BifurcationDiagram(nodes=[DiagramNode(root, None, None, None, 0)], param=param,
                           range=(a, b), depth=int(depth), kinds=kinds, tol=float(tol),
                           ramp=ramp, units=units)
    live = [problem]
    switch_kwargs = switch_kwargs or {}
    i = 0
    while i < len(d.nodes):
        node = d.nodes[i]
        if node.depth < depth and not node.is_torus:
            _switch_all(d, i, live, settings, switch_kwargs, max_branches)
        i += 1
    return d


def _check_inputs(system, param, range, depth, kinds) -> tuple:
    if param not in system.param_names:
        raise ValueError(f"param: unknown parameter {param!r}; valid: {list(system.param_names)}")
    try:
        a, b = (float(v) for v in range)
    except (TypeError, ValueError):
        raise ValueError(f"range must be (from, to), two numbers; got {range!r}") from None
    if not (np.isfinite(a) and np.isfinite(b)) or a == b:
        raise ValueError(f"range must be two different finite numbers; got {range!r}")
    if int(depth) != depth or depth < 0:
        raise ValueError(f"depth must be an integer >= 0, got {depth!r}")
    kinds = tuple(str(getattr(k, "value", k)).upper() for k in kinds)
    bad = sorted(set(kinds) - SWITCHABLE)
    if bad:
        raise ValueError(f"kinds: cannot switch at {bad}; valid: {sorted(SWITCHABLE)}")
    return kinds


def _root_branch(system, param, a, b, settings, x_rest, x0, params, amplitude_param,
                 amplitude, ntst, ncol):
    """(root Branch, its live problem, ramp Branch or None)."""
    if system.is_forced:
        from .periodic import frequency_response
        fr = frequency_response(system, a, b, amplitude_param=amplitude_param,
                                amplitude=amplitude, x_rest=x_rest, ntst=ntst, ncol=ncol,
                                settings=settings, params=params,
                                param=None if param == system.forcing_parameter else param)
        if fr.branch is None:
            raise RuntimeError(f"diagram: the ramp of {amplitude_param} stopped at "
                               f"{fr.ramp.status}: {fr.ramp.message}")
        return fr.branch, fr.problem, fr.ramp
    from .equilibria import EquilibriumProblem, find_equilibrium
    p = system.params(params) if isinstance(params, dict) else \
        np.array(system.defaults if params is None else params, float)
    p[system.param_index(param)] = a
    guess = np.zeros(system.n_states) if x0 is None else np.asarray(x0, float)
    eq = find_equilibrium(system, guess, p)
    if not eq.success:
        raise RuntimeError(f"diagram: no equilibrium found from x0 at {param}={a:g}: "
                           f"{eq.message} (give x0= nearer to one)")
    problem = EquilibriumProblem(system, param, p=p)
    br = continue_branch(problem, np.asarray(eq.x, float), a, settings)
    return br, problem, None


def _switch_all(d: BifurcationDiagram, i: int, live: list, settings, switch_kwargs,
                max_branches) -> None:
    """Append to ``d`` every branch switched from node ``i``'s special points."""
    node = d.nodes[i]
    for k, sp in enumerate(node.branch.special):
        if sp.kind.value not in d.kinds:
            continue
        if node.start is not None and d._close(sp.lam, node.start.lam):
            continue  # the start point, re-detected
        if sp.kind is PointKind.BP and sp.status != "located":
            d.failures.append({"parent": i, "kind": "BP", d.param: sp.lam,
                               "message": f"BP only approximately located, not switched: "
                                          f"{sp.data.get('message', '')} (a smaller "
                                          f"settings.locate_tol or ds_max may locate it)"})
            continue
        for direction in ((1, -1) if sp.kind is PointKind.BP else (0,)):
            if len(d.nodes) >= max_branches:
                d.failures.append({"parent": i, "kind": sp.kind.value, d.param: sp.lam,
                                   "message": f"max_branches={max_branches} reached: give a "
                                              f"larger max_branches= or a smaller depth="})
                return
            kw = dict(switch_kwargs.get(sp.kind.value, {}))
            st = kw.pop("settings", None if sp.kind is PointKind.TR else settings)
            if direction:
                st = dataclasses.replace(st, direction=direction, ds=abs(st.ds))
            try:
                new = _switch_one(node.branch, sp, st, live[i], kw)
            except (ValueError, RuntimeError, NotImplementedError, np.linalg.LinAlgError) as err:
                d.failures.append({"parent": i, "kind": sp.kind.value, d.param: sp.lam,
                                   "message": str(err)})
                continue
            d.nodes.append(DiagramNode(new, i, sp, k, node.depth + 1, direction))
            live.append(_live(new))


def _switch_one(branch, sp, settings, problem, kw):
    """``switching.switch``; a TR point goes to ``torus.continue_torus`` directly, as
    ``switch`` hands it a ``problem=`` keyword it does not take (its ``system=`` instead)."""
    from .switching import switch
    if sp.kind is PointKind.TR:
        if not (sp.data or {}).get("theta"):
            raise ValueError(f"no torus from the TR point at {branch.param}={sp.lam:.10g}: no "
                             f"complex multiplier pair on the unit circle")
        from .torus import continue_torus
        if problem is not None and branch.problem is None:
            kw.setdefault("system", problem.system)
        return continue_torus(branch, sp, settings, **kw)
    return switch(branch, sp, settings=settings, problem=problem, **kw)


def _live(branch):
    from .periodic import live_problem
    if not isinstance(branch, Branch):
        return None
    return live_problem(branch) or branch.problem


# ---------------------------------------------------------------------- helpers
def _specials(node) -> list:
    """Special points of a node as dicts {kind, value, params, amplitude, status,
    period_multiple}."""
    pm = _period_multiple(node)
    if node.is_torus:
        out = []
        for sp in node.branch.special_points:
            params = dict(sp.get("params", {}))
            val = params.get(node.branch.param)
            if val is not None:
                out.append({"kind": sp["kind"], "value": float(val), "params": params,
                            "amplitude": {}, "status": "located", "period_multiple": pm})
        return out
    return [{"kind": sp.kind.value, "value": float(sp.lam), "params": dict(sp.point.params),
             "amplitude": dict(sp.point.record.get("amplitude", {})), "status": sp.status,
             "period_multiple": pm} for sp in node.branch.special]


def _family_name(node) -> str:
    if node.is_torus:
        return "torus"
    cls = (node.branch.problem_description or {}).get("class", "")
    return "periodic" if cls == "PeriodicProblem" else "equilibria"


def _period_multiple(node):
    """Period in forcing periods (periodic orbits and tori), None for equilibria."""
    if node.is_torus:
        return int(node.branch.period_multiple)
    desc = node.branch.problem_description or {}
    return int(desc["period_multiple"]) if "period_multiple" in desc else None


def _first_label(nodes) -> str:
    for n in nodes:
        amp = n.branch.points[0].record.get("amplitude", {})
        if amp:
            return next(iter(amp))
    return "norm"


def _plot_torus(ax, node, color, label):
    tb = node.branch
    lam, amp, stable = tb.lam, tb.amplitude, tb.stable
    for j in range(len(lam) - 1):
        ax.plot(lam[j:j + 2], amp[j:j + 2], "-" if stable[j] else "--", color=color, lw=1.2,
                label=label if j == 0 else None)
    from ..plotting import special_label
    special_label(ax, "torus", (lam[-1], amp[-1]), color=color, fontsize=8)


def _encode_branch(br, arrays: dict, prefix: str) -> dict:
    """Header record of one branch; its arrays go to ``arrays`` under ``prefix``."""
    if isinstance(br, Branch):
        own: dict = {}
        head = encode(br, own)
        arrays.update({prefix + k: v for k, v in own.items()})
        return {"type": "Branch", "prefix": prefix, "header": head}
    with tempfile.TemporaryDirectory() as tmp:  # TorusBranch: its own JSON file format
        text = Path(br.save(Path(tmp) / "torus.json")).read_text(encoding="utf-8")
    return {"type": "TorusBranch", "json": text}


def _decode_branch(rec: dict, arrays: dict):
    if rec["type"] == "Branch":
        pre = rec["prefix"]
        own = {k[len(pre):]: v for k, v in arrays.items() if k.startswith(pre)}
        br = decode(rec["header"], own)
        # a special point's point is the branch point at its index (as Branch.load)
        br.special = [dataclasses.replace(sp, point=br.points[sp.index])
                      if 0 <= sp.index < len(br.points) else sp for sp in br.special]
        return br
    from .torus import TorusBranch
    with tempfile.TemporaryDirectory() as tmp:
        f = Path(tmp) / "torus.json"
        f.write_text(rec["json"], encoding="utf-8")
        return TorusBranch.load(f)
