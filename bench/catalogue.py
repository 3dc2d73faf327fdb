"""Every catalogue scene through the command line, as a user runs it (issue 17).

    .venv/bin/python bench/catalogue.py [--out docs] [--timeout 600] [SCENE ...]

Each scene file of ``config/scenes/`` and ``config/scenes/hard/`` runs as
``soft-gripper simulate FILE --json`` in a fresh process, in the integrator the
scene declares (no override): the row holds the process's wall time (cold:
interpreter, imports, kernels and the run), the integration's own wall time,
the integrator, which Jacobian it ran, steps and LU factorisations, and the
outcome (``ok``, or the diagnosis' quantity and time).  The target is at most
10 s per scene; a scene beyond it is marked.  One run per scene: the figures
are single cold runs, on whatever else the machine is doing at the time.

Writes ``catalogue.csv`` and the catalogue section of ``accuracy.md`` (between
``<!-- catalogue:begin -->`` and ``<!-- catalogue:end -->``, the rest of the
file kept) into ``--out``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import json
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from startup import write as write_section  # noqa: E402

SCENE_DIRS = ("config/scenes", "config/scenes/hard")
#: the target of issue 17: every catalogue scene in its declared integrator, s
TARGET_S = 10.0
BEGIN, END = "<!-- catalogue:begin -->", "<!-- catalogue:end -->"  # write_section's markers
COLUMNS = (
    "scene",
    "integrator",
    "jacobian",
    "rtol",
    "step_s",
    "sim_time_s",
    "process_s",
    "cpu_s",
    "integration_s",
    "steps",
    "nfev",
    "njev",
    "nlu",
    "outcome",
    "exit",
)


def scene_files(root=ROOT) -> list:
    """The catalogue's scene files, relative to ``root``, in directory order."""
    out = []
    for d in SCENE_DIRS:
        for f in sorted(os.listdir(os.path.join(root, d))):
            if f.endswith((".yaml", ".yml")):
                out.append(os.path.join(d, f))
    return out


def command() -> list:
    """``soft-gripper`` beside this interpreter (the installed entry point), else ``-m``."""
    exe = os.path.join(os.path.dirname(sys.executable), "soft-gripper")
    return [exe] if os.path.exists(exe) else [sys.executable, "-m", "soft_gripper.cli"]


def run_scene(path: str, timeout_s: float, root=ROOT) -> dict:
    """One fresh ``soft-gripper simulate PATH --json``: a row of :data:`COLUMNS`."""
    env = dict(os.environ)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    name = os.path.splitext(os.path.relpath(path, os.path.join(root, "config/scenes")))[0]
    row = dict.fromkeys(COLUMNS)
    row["scene"] = name
    t0 = time.perf_counter()
    timed_out = []

    def kill():
        timed_out.append(True)
        proc.kill()

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        proc = subprocess.Popen(
            command() + ["simulate", os.path.join(root, path), "--json"],
            stdout=out,
            stderr=err,
            text=True,
            env=env,
            cwd=root,
        )
        timer = threading.Timer(timeout_s, kill)
        timer.start()
        # wait4: the exit status and the CPU the process used (user + system), which on a
        # loaded machine is closer to an idle machine's wall time than the wall time is
        _, status, usage = os.wait4(proc.pid, 0)
        timer.cancel()
        row["process_s"] = time.perf_counter() - t0
        row["cpu_s"] = usage.ru_utime + usage.ru_stime
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if timed_out:
        row["outcome"] = f"timeout after {timeout_s:g} s"
        return row
    row["exit"] = os.waitstatus_to_exitcode(status)
    try:
        d = json.loads(stdout)
    except ValueError:
        last = (stderr.strip().splitlines() or ["no output"])[-1]
        row["outcome"] = f"exit {row['exit']}: {last[:120]}"
        return row
    diag = d.get("diagnosis")
    if "integrator" not in d:  # a fingertip press table: nothing integrated
        row["outcome"] = (
            "ok (press table)" if diag is None and row["exit"] == 0 else f"exit {row['exit']}"
        )
        return row
    st = d.get("settings", {})
    row.update(
        integrator=d["integrator"],
        jacobian=d.get("jacobian"),
        rtol=st.get("rtol"),
        step_s=st.get("step_s"),
        sim_time_s=d["sim_time_s"],
        integration_s=d["wall_time_s"],
        steps=d["steps"],
        nfev=d["nfev"],
        njev=d["njev"],
        nlu=d["nlu"],
    )
    row["outcome"] = "ok" if diag is None else f"{diag['quantity']} at t = {diag['time_s']:.4g} s"
    return row


def write_csv(path: str, rows: list) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)


def _fmt(v, spec="") -> str:
    return "–" if v is None else format(v, spec)


def section(rows: list, argv: list) -> str:
    """The catalogue section of accuracy.md (markdown, between the markers)."""
    cmd = " ".join([".venv/bin/python bench/catalogue.py"] + argv)
    ran = [r for r in rows if r["process_s"] is not None]
    over = [r["scene"] for r in ran if r["process_s"] > TARGET_S]
    over_cpu = [r["scene"] for r in ran if r["cpu_s"] is not None and r["cpu_s"] > TARGET_S]
    not_run = [r["scene"] for r in rows if r["process_s"] is None]
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    L = [
        BEGIN,
        "",
        "## The scene catalogue from the command line",
        "",
        "Every scene file of `config/scenes/` and `config/scenes/hard/` as a user runs it: "
        "`soft-gripper simulate FILE --json`, a fresh process, in the integrator the scene "
        "declares, with the analytic Jacobian wherever the method takes one (the default). "
        "*process* is the whole process's wall time (cold: interpreter, imports, kernels, the "
        "run, the JSON), *process CPU* the CPU time it used (user + system), *integration* "
        f"the run alone (wall). Target ≤ {TARGET_S:g} s per scene. "
        f"One run of single cold processes ({platform.machine()}, {os.cpu_count()} cores, "
        f"load average {load} at the end; where other jobs load the machine the wall times "
        "are upper figures and the CPU column is the closer estimate of an idle machine's "
        "wall time).",
        "",
        f"    {cmd}",
        "",
        "| scene | integrator | Jacobian | rtol / step | simulated (s) | process (s) | "
        "process CPU (s) | integration (s) | steps | nlu | outcome |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        setting = (
            f"rtol {r['rtol']:g}"
            if r["rtol"] is not None
            else f"h {r['step_s']:g} s"
            if r["step_s"] is not None
            else "–"
        )
        mark = " **(> target)**" if r["scene"] in over else ""
        L.append(
            f"| {r['scene']} | {_fmt(r['integrator'])} | {_fmt(r['jacobian'])} | "
            f"{setting} | {_fmt(r['sim_time_s'], '.3g')} | "
            f"{_fmt(r['process_s'], '.2f')}{mark} | {_fmt(r['cpu_s'], '.2f')} | "
            f"{_fmt(r['integration_s'], '.2f')} | {_fmt(r['steps'])} | {_fmt(r['nlu'])} | "
            f"{r['outcome']} |"
        )
    L += [
        "",
        (
            "Every scene within the target."
            if not over
            else f"Beyond the target in wall time: {', '.join(over)}; in CPU time: "
            f"{', '.join(over_cpu) or 'none'}."
        )
        + (f" Not run: {', '.join(not_run)}." if not_run else ""),
        "Outcome `ok` is a run to the scene's end; otherwise the diagnosis the run stopped "
        "with (exit 1), which for the hard scenes that leave the model's validity is the "
        "expected answer (`test/core/test_hard_cases.py`).",
        "",
        END,
    ]
    return "\n".join(L) + "\n"


def read_csv(path: str) -> list:
    """Rows of a ``catalogue.csv`` (numbers back to numbers; empty cells None)."""

    def value(k, v):
        if v == "" or v is None:
            return None
        if k in ("scene", "integrator", "jacobian", "outcome"):
            return v
        return int(v) if k in ("steps", "nfev", "njev", "nlu", "exit") else float(v)

    with open(path, newline="") as fh:
        return [{k: value(k, v) for k, v in r.items()} for r in csv.DictReader(fh)]


def write_md(path: str, text: str) -> None:
    """Replace the catalogue section of ``path`` (append it where there is none)."""
    write_section(path, text, "catalogue", "")


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scenes", nargs="*", help="scene files (default: the whole catalogue)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--timeout", type=float, default=600.0, help="per scene, s")
    ap.add_argument(
        "--jobs",
        type=int,
        default=1,
        help="scenes run at once (the wall times then share the machine; cpu_s not)",
    )
    ap.add_argument(
        "--budget",
        type=float,
        default=None,
        help="start no scene after this many seconds (the rest: not run)",
    )
    ap.add_argument(
        "--docs-from-csv",
        action="store_true",
        help="only rewrite accuracy.md's section from --out's catalogue.csv "
        "(scenes missing from it: not run)",
    )
    ap.add_argument(
        "--as-run",
        default="",
        help="with --docs-from-csv: the options of the run that wrote the CSV",
    )
    args = ap.parse_args(argv)
    files = args.scenes or scene_files()
    os.makedirs(args.out, exist_ok=True)
    if args.docs_from_csv:
        done = {r["scene"]: r for r in read_csv(os.path.join(args.out, "catalogue.csv"))}
        rows = []
        for f in files:
            name = os.path.splitext(os.path.relpath(f, "config/scenes"))[0]
            rows.append(
                done.get(name)
                or dict(dict.fromkeys(COLUMNS), scene=name, outcome="not run (out of time)")
            )
        write_md(os.path.join(args.out, "accuracy.md"), section(rows, args.as_run.split()))
        return 0
    t_start = time.perf_counter()
    rows = {}

    def one(f):
        if args.budget is not None and time.perf_counter() - t_start > args.budget:
            r = dict.fromkeys(COLUMNS)
            r.update(
                scene=os.path.splitext(os.path.relpath(f, "config/scenes"))[0],
                outcome=f"not run (the run's budget of {args.budget:g} s was spent)",
            )
            return f, r
        return f, run_scene(f, args.timeout)

    with concurrent.futures.ThreadPoolExecutor(max(1, args.jobs)) as pool:
        for f, r in pool.map(one, files):
            rows[f] = r
            print(
                f"{r['scene']:<34} {_fmt(r['integrator']):<14} "
                f"{_fmt(r['process_s'], '7.2f')} s  cpu {_fmt(r['cpu_s'], '7.2f')} s  "
                f"{r['outcome']}",
                flush=True,
            )
            write_csv(os.path.join(args.out, "catalogue.csv"), list(rows.values()))
    if not args.scenes:  # a partial run does not rewrite the docs' table
        # the command as run, without where its output went
        shown = [a for a, prev in zip(argv, [None] + argv) if "--out" not in (a, prev)]
        write_md(os.path.join(args.out, "accuracy.md"), section(list(rows.values()), shown))
    return 0


if __name__ == "__main__":
    sys.exit(main())
