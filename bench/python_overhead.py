#!/usr/bin/env python3
"""The Python package's costs, measured side by side: import time, the overhead of one
`gelcollapse.run` over the same run from the CLI (interleaved, median of 20), and thread scaling
(1, 2 and 4 runs in as many threads against the same runs one after another).

Run: python/.venv/bin/python bench/python_overhead.py [--bin target/release/gelcollapse]
Writes bench/python-overhead.json.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import threading
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bin", default=str(ROOT / "target" / "release" / "gelcollapse"))
    ap.add_argument("--repeats", type=int, default=20)
    a = ap.parse_args()
    py = sys.executable
    imports = []
    for _ in range(a.repeats):
        out = subprocess.run([py, "-X", "importtime", "-c", "import gelcollapse"],
                             capture_output=True, text=True, check=True).stderr
        last = [l for l in out.splitlines() if l.rstrip().endswith("| gelcollapse")][-1]
        imports.append(int(last.split("|")[1]) / 1e6)
    import gelcollapse as gc

    flags = ["--cells", "200", "--t-end", "1", "--solver", "cvode"]
    case = gc.Case(cells=200)
    cli, lib, solver = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(a.repeats):
            t0 = time.perf_counter()
            subprocess.run([a.bin, "run", *flags, "--out", f"{tmp}/r{i}", "--no-progress"],
                           check=True, capture_output=True)
            cli.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            r = gc.run(case, solver="cvode", t_end=1)
            lib.append(time.perf_counter() - t0)
            solver.append(r.summary["solver"]["wall_s"])
    big = gc.Case(cells=1000)
    kw = dict(solver="cvode", t_end=2, rtol=1e-8)
    gc.run(big, **kw)
    scaling = {}
    for k in (1, 2, 4):
        t0 = time.perf_counter()
        for _ in range(k):
            gc.run(big, **kw)
        seq = time.perf_counter() - t0
        threads = [threading.Thread(target=gc.run, args=(big,), kwargs=kw) for _ in range(k)]
        t0 = time.perf_counter()
        for th in threads:
            th.start()
        for th in threads:
            th.join()
        par = time.perf_counter() - t0
        scaling[k] = {"sequential_s": seq, "threads_s": par, "speedup": seq / par}
    med = statistics.median
    result = {
        "import_s_median": med(imports),
        "cli_run_s_median": med(cli),
        "python_run_s_median": med(lib),
        "solver_wall_s_median": med(solver),
        "python_over_cli": med(lib) / med(cli),
        "python_minus_solver_s_median": med([l - s for l, s in zip(lib, solver)]),
        "thread_scaling_N1000_cvode_t2": scaling,
        "repeats": a.repeats,
        "case": "phi0 0.25, U 30, N 200, cvode, t_end 1 (CLI writes its outputs; Python returns arrays)",
    }
    (ROOT / "bench" / "python-overhead.json").write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
