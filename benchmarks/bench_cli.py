#!/usr/bin/env python3
"""End-to-end benchmark of ``urdfdyn inverse`` against a plain pandas + Pinocchio script.

Usage::

    python benchmarks/bench_cli.py                 # 1,000,000 rows, 3 interleaved repetitions
    python benchmarks/bench_cli.py --rows 100000   # a quick check

Generates a Panda trajectory CSV (robots/panda.urdf; t, q, qd, qdd of the analytic motion
of robots/make_panda_traj.py, sampled at 1 kHz, every number printed with repr) into
benchmarks/out/ (gitignored), then times, interleaved and ``--reps`` times each:

* ``urdfdyn inverse robots/panda.urdf TRAJ.csv -o OUT.csv`` (the installed executable), and
* a plain script: pandas.read_csv, a Python loop of pinocchio.rnea over the rows (joints
  matched by name, mimic coupled), pandas.DataFrame.to_csv;

optionally also ``urdfdyn inverse`` on the positions-only file (``--q-only``: derivatives by
differentiation). Wall time is measured around each process (start-up included), peak
memory is the process's maximum resident set size (GNU time's %M, else ``os.wait4``). Both
outputs are compared (|Δτ| <= 1e-9 (1 + |τ|)).
Prints a markdown table and writes benchmarks/out/bench_cli.json. Not a test.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "out"
PANDA = ROOT / "robots" / "panda.urdf"

BASELINE = textwrap.dedent(
    '''
    """Baseline: pandas in, a Python loop of pinocchio.rnea, pandas out."""
    import sys

    import numpy as np
    import pandas as pd
    import pinocchio as pin

    urdf, traj, out = sys.argv[1:4]
    model = pin.buildModelFromUrdf(urdf, mimic=True)
    data = model.createData()
    names = [n for n, j in list(zip(model.names, model.joints))[1:]  # [0]: the universe
             if j.nv > 0 and "Mimic" not in j.shortname()]
    idx_q = [model.joints[model.getJointId(n)].idx_q for n in names]
    idx_v = [model.joints[model.getJointId(n)].idx_v for n in names]
    df = pd.read_csv(traj)
    q = df[[f"q_{n}" for n in names]].to_numpy()
    qd = df[[f"qd_{n}" for n in names]].to_numpy()
    qdd = df[[f"qdd_{n}" for n in names]].to_numpy()
    tau = np.empty_like(q)
    Q = pin.neutral(model)
    V = np.zeros(model.nv)
    A = np.zeros(model.nv)
    for i in range(len(q)):
        Q[idx_q] = q[i]
        V[idx_v] = qd[i]
        A[idx_v] = qdd[i]
        tau[i] = pin.rnea(model, data, Q, V, A)[idx_v]
    res = pd.DataFrame(tau, columns=[f"tau_{n}" for n in names])
    res.insert(0, "t", df["t"])
    res.to_csv(out, index=False)
    '''
)


def _generator():
    spec = importlib.util.spec_from_file_location("make_panda_traj", ROOT / "robots" /
                                                  "make_panda_traj.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def generate(path: Path, rows: int, q_only: bool) -> None:
    """The analytic Panda motion at 1 kHz, vectorized (same formulas as make_panda_traj)."""
    from urdfdyn.trajectory import format_rows

    gen = _generator()
    names = gen.COORDINATES
    header = ["t"] + [f"q_{n}" for n in names]
    if not q_only:
        header += [f"qd_{n}" for n in names] + [f"qdd_{n}" for n in names]
    tmp = path.with_suffix(".part")
    with open(tmp, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(header) + "\n")
        block = 100_000
        for start in range(0, rows, block):
            t = np.arange(start, min(start + block, rows)) / gen.RATE_HZ
            q = np.tile(np.array(gen.CENTRE), (len(t), 1))
            qd = np.zeros_like(q)
            qdd = np.zeros_like(q)
            for j, terms in enumerate(gen.TERMS):
                for amp, freq, phase in terms:
                    w = 2 * np.pi * freq
                    s, c = np.sin(w * t + phase), np.cos(w * t + phase)
                    q[:, j] += amp * s
                    qd[:, j] += amp * w * c
                    qdd[:, j] -= amp * w * w * s
            values = q if q_only else np.hstack([q, qd, qdd])
            f.write(format_rows(values, [repr(x) for x in t.tolist()]))
    tmp.replace(path)


def timed(cmd: list[str]) -> tuple[float, float]:
    """(wall seconds, peak RSS in MB) of one process.

    The peak RSS comes from GNU time (``/usr/bin/time -f %M``) when it exists: a child forked
    directly from this (big) benchmark process would count the parent's pages it started
    with. Otherwise from ``os.wait4`` (ru_maxrss).
    """
    gnu_time = shutil.which("time") or ("/usr/bin/time" if os.path.exists("/usr/bin/time")
                                        else None)
    rss_file = OUT / ".maxrss"
    full = [gnu_time, "-f", "%M", "-o", str(rss_file), *cmd] if gnu_time else cmd
    t0 = time.perf_counter()
    p = subprocess.Popen(full, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode()
    p.stderr.close()
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({p.returncode}):\n{err}")
    if gnu_time:
        rss_kb = float(rss_file.read_text().split()[-1])
        rss_file.unlink()
    else:
        rss_kb = usage.ru_maxrss
    return wall, rss_kb / 1024


def check_same(a: Path, b: Path) -> float:
    """Largest |Δτ| / (1 + |τ|) between the two outputs (read with pandas)."""
    import pandas as pd

    x, y = pd.read_csv(a), pd.read_csv(b)
    assert list(x.columns) == list(y.columns), (list(x.columns), list(y.columns))
    xv, yv = x.to_numpy(), y.to_numpy()
    assert xv.shape == yv.shape
    return float((np.abs(xv - yv) / (1 + np.abs(yv))).max())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--q-only", action="store_true",
                    help="also time urdfdyn on the positions-only file (differentiation path)")
    ap.add_argument("--regenerate", action="store_true", help="rewrite the input CSVs")
    args = ap.parse_args(argv)

    exe = shutil.which("urdfdyn") or str(Path(sys.executable).parent / "urdfdyn")
    OUT.mkdir(parents=True, exist_ok=True)
    full = OUT / f"panda_{args.rows}.csv"
    qonly = OUT / f"panda_{args.rows}_q_only.csv"
    for path, q_only in ((full, False), (qonly, True)):
        if q_only and not args.q_only:
            continue
        if args.regenerate or not path.exists():
            t0 = time.perf_counter()
            generate(path, args.rows, q_only)
            print(f"generated {path} ({path.stat().st_size / 1e6:.0f} MB) "
                  f"in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    baseline = OUT / "baseline_pandas_pinocchio.py"
    baseline.write_text(BASELINE, encoding="utf-8")

    runs = {
        "urdfdyn inverse": [exe, "inverse", str(PANDA), str(full), "-o",
                            str(OUT / "tau_urdfdyn.csv")],
        "pandas + pinocchio.rnea loop": [sys.executable, str(baseline), str(PANDA), str(full),
                                         str(OUT / "tau_baseline.csv")],
    }
    if args.q_only:
        runs["urdfdyn inverse (q only, differentiated)"] = [
            exe, "inverse", str(PANDA), str(qonly), "-o", str(OUT / "tau_urdfdyn_q_only.csv")]
    results: dict[str, list[tuple[float, float]]] = {k: [] for k in runs}
    for rep in range(args.reps):
        for name, cmd in runs.items():
            wall, rss = timed(cmd)
            results[name].append((wall, rss))
            print(f"rep {rep + 1}/{args.reps}  {name}: {wall:.2f} s, {rss:.0f} MB",
                  file=sys.stderr)
    agreement = check_same(OUT / "tau_urdfdyn.csv", OUT / "tau_baseline.csv")

    base = statistics.median(w for w, _ in results["pandas + pinocchio.rnea loop"])
    rows_out = []
    print(f"\n{args.rows:,} rows, robots/panda.urdf (nq = 8), median of {args.reps}, "
          f"{platform.processor() or platform.machine()}, Python {platform.python_version()}\n")
    print("| run | median [s] | min [s] | max [s] | rows/s | peak RSS [MB] | time vs baseline |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, rs in results.items():
        walls = [w for w, _ in rs]
        med = statistics.median(walls)
        rss = max(r for _, r in rs)
        rows_out.append({"run": name, "command": runs[name], "wall_s": walls,
                         "median_s": med, "peak_rss_mb": rss, "ratio_to_baseline": med / base,
                         "rows_per_s": args.rows / med})
        print(f"| {name} | {med:.2f} | {min(walls):.2f} | {max(walls):.2f} | "
              f"{args.rows / med:,.0f} | {rss:.0f} | {med / base:.2f} |")
    print(f"\nmax |Δτ|/(1+|τ|) between urdfdyn and the baseline: {agreement:.1e}")
    report = {
        "rows": args.rows, "reps": args.reps, "input_bytes": full.stat().st_size,
        "python": platform.python_version(), "machine": platform.machine(),
        "cpu_count": os.cpu_count(), "results": rows_out, "max_rel_difference": agreement,
    }
    (OUT / "bench_cli.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {OUT / 'bench_cli.json'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
