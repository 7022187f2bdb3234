"""``urdfdyn info ROBOT.urdf [--json]``."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from ._common import load_model, use_utf8


def _num(x: float) -> float | None:
    """JSON has no infinity: unbounded limits are null."""
    x = float(x)
    return x if math.isfinite(x) else None


def _fmt(x: float) -> str:
    return f"{x:g}" if math.isfinite(x) else ("-inf" if x < 0 else "inf")


def _axis(a: Any) -> str:
    return "[" + " ".join(_fmt(float(v)) for v in a) + "]"


def describe(model: Any) -> dict[str, Any]:
    """Everything ``urdfdyn info`` shows, as a JSON-able dict."""
    coords = []
    for k, name in enumerate(model.joint_names):
        j = next(j for j in model.joints if j.name == name)
        coords.append({
            "index": k, "name": j.name, "type": j.type,
            "axis": [float(v) for v in j.axis],
            "parent_link": j.parent_link, "child_link": j.child_link,
            "lower": _num(j.lower), "upper": _num(j.upper),
            "effort": _num(j.effort), "velocity": _num(j.velocity),
            "mimic": None if j.mimic is None else {
                "joint": j.mimic.joint, "multiplier": j.mimic.multiplier,
                "offset": j.mimic.offset,
            },
        })
    coupled = [
        {
            "name": j.name, "type": j.type, "axis": [float(v) for v in j.axis],
            "parent_link": j.parent_link, "child_link": j.child_link,
            "mimics": j.mimic.joint, "multiplier": j.mimic.multiplier,
            "offset": j.mimic.offset,
        }
        for j in model.joints if j.coordinate < 0 and j.mimic is not None
    ]
    links = [
        {"name": link.name, "mass": float(link.mass), "parent_joint": link.parent_joint}
        for link in model.links
    ]
    return {
        "name": model.name,
        "source": str(model.source),
        "dof": model.nq,
        "root_link": model.root_link,
        "total_mass": float(model.total_mass),
        "joints": coords,
        "coupled_mimic_joints": coupled,
        "links": links,
        "urdf_joints": [
            {"name": n, "type": t, "parent_link": p, "child_link": c}
            for n, t, p, c in model.urdf_joints
        ],
        "tree": tree_lines(model),
        "warnings": list(model.warnings),
    }


def tree_lines(model: Any) -> list[str]:
    """The kinematic tree as indented text, one line per link; a link's line starts with
    the joint that carries it (fixed joints included)."""
    mass = {link.name: float(link.mass) for link in model.links}
    moving = {j.name: j for j in model.joints}
    coord = {n: k for k, n in enumerate(model.joint_names)}
    children: dict[str, list[tuple[str, str, str]]] = {}
    for name, jtype, parent, child in model.urdf_joints:
        children.setdefault(parent, []).append((name, jtype, child))
    for kids in children.values():
        kids.sort()

    def label(jname: str, jtype: str) -> str:
        if jname in coord:
            return f"{jname} ({jtype}, q[{coord[jname]}])"
        j = moving.get(jname)
        if j is not None and j.mimic is not None:
            m = j.mimic
            return f"{jname} ({jtype}, mimic {m.multiplier:g}*{m.joint}{m.offset:+g})"
        return f"{jname} ({jtype})"

    lines = [f"{model.root_link}  [{mass.get(model.root_link, 0.0):g} kg]"]
    # Iterative depth-first walk (long chains must not hit the recursion limit).
    stack: list[tuple[str, str, str, str, bool]] = []
    for i, (jn, jt, ch) in enumerate(reversed(children.get(model.root_link, []))):
        stack.append((jn, jt, ch, "", i == 0))
    while stack:
        jn, jt, ch, indent, last = stack.pop()
        branch = "└── " if last else "├── "
        lines.append(f"{indent}{branch}{label(jn, jt)} -> {ch}  [{mass.get(ch, 0.0):g} kg]")
        below = indent + ("    " if last else "│   ")
        for i, (jn2, jt2, ch2) in enumerate(reversed(children.get(ch, []))):
            stack.append((jn2, jt2, ch2, below, i == 0))
    return lines


def _table(rows: list[list[str]], header: list[str]) -> list[str]:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    out = ["  " + "  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True)).rstrip()]
    for r in rows:
        out.append("  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip())
    return out


def text(model: Any) -> str:
    d = describe(model)
    n_fixed = sum(1 for j in model.urdf_joints if j[1] == "fixed")
    lines = [
        f"robot {d['name']!r} ({d['source']})",
        f"  DoF {d['dof']}, {len(model.joints)} moving joints "
        f"({len(d['coupled_mimic_joints'])} coupled mimic), {n_fixed} fixed joints, "
        f"{len(d['links'])} links, total mass {d['total_mass']:g} kg",
        "",
        "Joints (q order):",
    ]

    def lim(x: float | None, neg: bool) -> str:
        return ("-inf" if neg else "inf") if x is None else f"{x:g}"

    rows = [
        [str(c["index"]), c["name"], c["type"], _axis(c["axis"]), c["parent_link"],
         lim(c["lower"], True), lim(c["upper"], False), lim(c["effort"], False),
         lim(c["velocity"], False)]
        for c in d["joints"]
    ]
    lines += _table(rows, ["q", "joint", "type", "axis", "parent link", "lower", "upper",
                           "effort", "velocity"]) if rows else ["  (none)"]
    if d["coupled_mimic_joints"]:
        lines += ["", "Coupled mimic joints (theta = multiplier * theta_joint + offset):"]
        lines += _table(
            [[m["name"], m["type"], _axis(m["axis"]), m["parent_link"], m["mimics"],
              f"{m['multiplier']:g}", f"{m['offset']:g}"] for m in d["coupled_mimic_joints"]],
            ["joint", "type", "axis", "parent link", "mimics", "multiplier", "offset"],
        )
    lines += ["", "Links:"]
    lines += _table([[link["name"], f"{link['mass']:g}"] for link in d["links"]],
                    ["link", "mass [kg]"])
    lines += [f"  total mass: {d['total_mass']:g} kg", "", "Tree:"]
    lines += ["  " + s for s in d["tree"]]
    lines += ["", "Warnings:"]
    lines += [f"  {w}" for w in d["warnings"]] or ["  (none)"]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    model = load_model(args.robot, mimic=not args.no_mimic, show_warnings=False)
    use_utf8(sys.stdout)
    if args.json:
        sys.stdout.write(json.dumps(describe(model), indent=2, allow_nan=False,
                                    ensure_ascii=False) + "\n")
    else:
        sys.stdout.write(text(model))
    sys.stdout.flush()
    return 0
