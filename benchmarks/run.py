"""``python3 build.py bench [--quick]``: run every benchmark, write BENCHMARKS.md and benchmarks/latest.json.

Each section is a module with ``run(quick=...) -> dict`` and ``markdown(results) -> str``.
Numbers come from this machine in this run; ratios are measured side by side.  With
``--only``, the sections not run are kept from the previous ``latest.json`` of the same kind
(full or quick) and their tables written again from it, so re-running one section updates
its tables without losing the others'; the header says which sections ran when.
"""
from __future__ import annotations

import argparse
import datetime as _dt
import importlib
import json
import os
import platform
import sys
import time
import traceback
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Accuracy first: it renders (and caches) the studio walks that later sections reuse.
SECTIONS = ("benchmarks.bench_accuracy", "benchmarks.bench_real", "benchmarks.bench_closed_loop",
            "benchmarks.bench_measure", "benchmarks.bench_blend", "benchmarks.bench_blender",
            "benchmarks.bench_retarget", "benchmarks.bench_motion_library", "benchmarks.bench_batch")


def machine() -> dict:
    import numpy

    import gait_core

    info = {"date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
            "python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cores": os.cpu_count(),
            "numpy": numpy.__version__, "gait_core": gait_core.__version__}
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    info["processor"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        import cv2
        info["opencv"] = cv2.__version__
    except ImportError:
        pass
    return info


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="build.py bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run: fewer repeats and cases")
    parser.add_argument("--only", action="append", help="run only the sections whose name contains this")
    parser.add_argument("--floor", action="store_true",
                        help="closed loop: also build each rate-defined subject with its own rates (the floor)")
    args = parser.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    results, texts = {"machine": machine(), "quick": args.quick}, []
    previous = _previous_results(quick=args.quick) if args.only else {}
    ran, kept = [], []
    for name in SECTIONS:
        key = name.rsplit(".", 1)[-1]
        if args.only and not any(part in name for part in args.only):
            if key in previous:
                results[key] = previous[key]
                texts.append(_markdown_again(name, previous[key]))
                kept.append(key)
            continue
        ran.append(key)
        started = time.perf_counter()
        print(f"bench: {name} ...", flush=True)
        try:
            module = importlib.import_module(name)
            options = {"floor": True} if args.floor and name.endswith("closed_loop") else {}
            section = module.run(quick=args.quick, **options)
            text = module.markdown(section)
        except Exception:  # one broken section must not hide the others' numbers
            error = traceback.format_exc()
            print(error, file=sys.stderr, flush=True)
            section = {"error": error}
            last = error.strip().splitlines()[-1]
            text = f"## {name}\n\n**Section failed** ({time.perf_counter() - started:.0f} s): `{last}`\n"
        section["bench_seconds"] = time.perf_counter() - started
        section["run_at"] = results["machine"]["date"]
        results[key] = section
        texts.append(text)
        print(text, flush=True)
    m = results["machine"]
    command = "python3 build.py bench" + (" --quick" if args.quick else "") + "".join(
        f" --only {part}" for part in args.only or ())
    if kept:
        results["kept_sections"] = {key: results[key].get("run_at") for key in kept}
        when = ", ".join(f"{key} ({results[key].get('run_at') or 'date unknown'})" for key in kept)
        how = f"re-ran {', '.join(ran) or 'no section'}; kept from the previous run: {when}"
    else:
        how = "all sections in this run" if not args.only else f"ran {', '.join(ran) or 'no section'} only"
    header = ["# Benchmarks", "",
              f"Written by `{command}` on {m['date']} ({how}): "
              f"{m['processor']}, {m['cores']} cores, Python {m['python']}, numpy {m['numpy']}, "
              f"OpenCV {m.get('opencv', '?')}, gait_core {m['gait_core']}. "
              "Machine-readable: [benchmarks/latest.json](benchmarks/latest.json).", ""]
    results["verdicts"] = _verdicts(results)
    (ROOT / "BENCHMARKS.md").write_text("\n".join(header + _glance(results["verdicts"]) + texts) + "\n",
                                        encoding="utf-8")
    (ROOT / "benchmarks" / "latest.json").write_text(json.dumps(results, indent=2, default=float) + "\n",
                                                     encoding="utf-8")
    print("bench: wrote BENCHMARKS.md and benchmarks/latest.json")
    return 0


_SECTION_LABELS = {"bench_accuracy": "accuracy", "bench_real": "real footage", "bench_closed_loop": "closed loop",
                   "bench_measure": "speed", "bench_blend": "blend solve", "bench_blender": "Blender",
                   "bench_retarget": "retargeting", "bench_motion_library": "motion library",
                   "bench_batch": "batch"}


def _verdicts(results: dict) -> list[dict]:
    """Every section's targets, judged as its own tables judge them: ``{"section", "target",
    "figure", "ok"}`` (``ok`` None: not judged, e.g. skipped)."""
    found = []
    for name in SECTIONS:
        key = name.rsplit(".", 1)[-1]
        section = results.get(key)
        if not isinstance(section, dict):
            continue
        if "error" in section:
            found.append({"section": key, "target": "the whole section", "figure": "failed", "ok": False})
            continue
        try:
            judge = getattr(importlib.import_module(name), "verdicts", None)
            for verdict in judge(section) if judge is not None else ():
                found.append({"section": key, **verdict})
        except Exception as error:  # saved by an older version of the section
            found.append({"section": key, "target": "its targets", "ok": None,
                          "figure": f"could not be read ({type(error).__name__}: {error})"})
    return found


def _glance(verdicts: list[dict]) -> list[str]:
    """The report's first table: each target, this run's figure, PASS or FAIL."""
    if not verdicts:
        return []
    lines = ["## Targets at a glance", "", "| section | target | this run | result |", "|---|---|---|---|"]
    for v in verdicts:
        result = "—" if v["ok"] is None else ("**PASS**" if v["ok"] else "**FAIL**")
        lines.append(f"| {_SECTION_LABELS.get(v['section'], v['section'])} | {v['target']} | {v['figure']} "
                     f"| {result} |")
    judged = [v for v in verdicts if v["ok"] is not None]
    failed = [v for v in judged if not v["ok"]]
    missed = "; ".join(f"{_SECTION_LABELS.get(v['section'], v['section'])}, {v['target']}" for v in failed)
    met = f"{len(judged) - len(failed)} of {len(judged)} targets met"
    lines += ["", met + (f"; not met: {missed}." if failed else "."), ""]
    return lines


def _previous_results(*, quick: bool) -> dict:
    """The sections of the previous ``latest.json`` if it is of the same kind (full or quick)
    and readable; otherwise none."""
    try:
        previous = json.loads((ROOT / "benchmarks" / "latest.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    if not isinstance(previous, dict) or bool(previous.get("quick")) != quick:
        return {}
    date = (previous.get("machine") or {}).get("date")
    sections = {}
    for name in SECTIONS:
        key = name.rsplit(".", 1)[-1]
        if isinstance(previous.get(key), dict):
            section = dict(previous[key])
            section.setdefault("run_at", (previous.get("kept_sections") or {}).get(key, date))
            sections[key] = section
    return sections


def _markdown_again(name: str, section: dict) -> str:
    """A kept section's tables, written again from its saved results."""
    if "error" in section:
        last = str(section["error"]).strip().splitlines()[-1] if str(section["error"]).strip() else "?"
        return f"## {name}\n\n**Section failed** (kept from {section.get('run_at')}): `{last}`\n"
    try:
        return importlib.import_module(name).markdown(section)
    except Exception as error:  # saved by an older version of the section: say so, keep going
        return (f"## {name}\n\n**Kept from {section.get('run_at')}, but its tables could not be written again** "
                f"(`{type(error).__name__}: {error}`); run `python3 build.py bench --only {name.rsplit('_', 1)[-1]}`.\n")


if __name__ == "__main__":
    sys.exit(main())
