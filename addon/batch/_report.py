"""The batch's report: ``OUT/report.json`` and ``OUT/report.html`` (one row per person).

Both are rewritten atomically after every person, so a watching batch's report is always
current and never half written.  The HTML needs no server or script: thumbnails and links
are relative to ``OUT``.
"""
from __future__ import annotations

import html
import json
import math
import os
import tempfile
from pathlib import Path

REPORT_SCHEMA = "gait-batch-report/1"

# Key features in the report: (features.json field, label, unit, format).
KEY_FEATURES = (("height_m", "height", "m", "{:.2f}"), ("width_m", "width", "m", "{:.2f}"),
                ("gait_period_s", "period", "s", "{:.2f}"), ("cadence_steps_per_min", "cadence", "steps/min", "{:.0f}"),
                ("speed_m_per_s", "speed", "m/s", "{:.2f}"), ("step_length_m", "step", "m", "{:.2f}"),
                ("arm_swing_front_left", "arm swing front L", "px", "{:.0f}"),
                ("arm_swing_front_right", "arm swing front R", "px", "{:.0f}"),
                ("stoop_back_slope_deg", "stoop", "°", "{:.1f}"))


def summary_of(folder: Path, outputs: dict) -> dict:
    """The key features and non-zero blend rates of a person's outputs (for the report)."""
    result: dict = {"features": {}, "rates": {}}
    for kind, target in (("features", "features"), ("blend_rates", "rates")):
        record = outputs.get(kind)
        if not record:
            continue
        try:
            data = json.loads((folder / record["file"]).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if target == "features":
            result["features"] = {name: data.get(name) for name, *_ in KEY_FEATURES}
        else:
            for part in ("body", "motion"):
                rates = data.get(part, {})
                rates = rates.get("rates", rates) if isinstance(rates, dict) else {}
                result["rates"][part] = {m: round(float(v), 4) for m, v in rates.items()
                                         if isinstance(v, (int, float)) and v > 0.005}
    return result


def _write_atomic(path: Path, text: str) -> None:
    handle, partial = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(partial, 0o666 & ~umask)   # as an ordinary file, not mkstemp's owner-only
        os.replace(partial, path)
    except BaseException:
        Path(partial).unlink(missing_ok=True)
        raise


def write_reports(out_dir: Path, report: dict) -> None:
    _write_atomic(out_dir / "report.json", json.dumps(report, indent=1, allow_nan=False, default=str) + "\n")
    _write_atomic(out_dir / "report.html", render_html(report))


def _number(value, fmt: str) -> str:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return "—"
    return fmt.format(value)


_STYLE = """
body { font: 14px/1.4 system-ui, sans-serif; margin: 1.5em; color: #222; }
table { border-collapse: collapse; width: 100%; }
th, td { border-bottom: 1px solid #ddd; padding: 6px 8px; text-align: left; vertical-align: top; }
th { background: #f4f4f4; }
img { width: 240px; height: auto; border: 1px solid #ccc; }
.done { color: #126b12; } .skipped { color: #1b4f9c; } .failed { color: #b00020; font-weight: bold; }
.error { color: #b00020; max-width: 36em; font-weight: normal; }
dl { margin: 0; display: grid; grid-template-columns: auto auto; gap: 0 8px; }
dt { color: #666; white-space: nowrap; } dd { margin: 0; white-space: nowrap; }
.muted { color: #777; }
"""


def render_html(report: dict) -> str:
    """The report as one HTML5 page: a row per person with sheet thumbnail, key features,
    blend rates, links to the preview and the files, status, timings and any error."""
    e = html.escape
    counts = report.get("counts", {})
    rows = []
    for person in report.get("people", []):
        status = person.get("status", "")
        outputs = person.get("outputs") or {}
        name = person["person"]

        def link(kind, label):
            record = outputs.get(kind)
            return f'<a href="{e(name)}/{e(record["file"])}">{e(label)}</a>' if record else ""

        sheet = outputs.get("sheet")
        thumb = (f'<a href="{e(name)}/{e(sheet["file"])}"><img src="{e(name)}/{e(sheet["file"])}" '
                 f'alt="measurement sheet of {e(name)}"></a>') if sheet and status != "failed" else ""
        features = person.get("features") or {}
        feature_list = "".join(
            f"<dt>{e(label)}</dt><dd>{e(_number(features.get(field), fmt))} {e(unit)}</dd>"
            for field, label, unit, fmt in KEY_FEATURES if field in features)
        rates = person.get("rates") or {}
        rate_list = "".join(
            f"<dt>{e(part)}</dt><dd>{'<br>'.join(e(f'{m} {v:.2f}') for m, v in values.items())}</dd>"
            for part, values in rates.items() if values)
        seconds = person.get("seconds") or {}
        timing = ", ".join(f"{e(stage)} {value:.1f} s" for stage, value in seconds.items()
                           if isinstance(value, (int, float)))
        made = person.get("made") or {}
        if made.get("seconds"):   # skipped: when and how fast it was made
            timing += ("<br><span class=\"muted\">made " + e(str(made.get("finished") or "")) + ": "
                       + ", ".join(f"{e(stage)} {value:.1f} s" for stage, value in made["seconds"].items()
                                   if isinstance(value, (int, float))) + "</span>")
        memory = person.get("peak_memory_mib", made.get("peak_memory_mib"))
        memory = memory if memory is not None else made.get("peak_memory_mib")
        if isinstance(memory, (int, float)) and math.isfinite(memory):
            timing += f"<br><span class=\"muted\">peak memory {memory:.0f} MiB</span>"
        files = "<br>".join(x for x in (link("preview", "preview"), link("blend", ".blend"), link("gltf", "glTF"),
                                        link("features", "features"), link("blend_rates", "blend rates"))
                           if x) if status != "failed" else ""
        log = f'<a href="{e(person["log"])}">log</a>' if person.get("log") else ""
        error = f'<div class="error">{e(person["error"])}</div>' if person.get("error") else ""
        rows.append(
            f'<tr id="{e(name)}"><td><strong>{e(name)}</strong></td>'
            f'<td class="{e(status)}">{e(status)}{error}</td>'
            f"<td>{thumb}</td><td><dl>{feature_list}</dl></td><td><dl>{rate_list}</dl></td>"
            f"<td>{files}{'<br>' if files and log else ''}{log}</td><td>{timing}</td></tr>")
    header = (f"{counts.get('done', 0)} made, {counts.get('skipped', 0)} unchanged (skipped), "
              f"{counts.get('failed', 0)} failed, of {len(report.get('people', []))}")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>Gait Character batch: {e(str(report.get("out_dir", "")))}</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>Gait Character batch</h1>
<p>{e(header)}. Scheduler: {e(str(report.get("scheduler", "")))} ({e(str(report.get("workers", "?")))} at once); started {e(str(report.get("started", "")))},
updated {e(str(report.get("updated", "")))}; wall time {e(_number(report.get("wall_s"), "{:.1f}"))} s.</p>
<table>
<thead><tr><th>person</th><th>status</th><th>sheet</th><th>key features</th><th>blend rates</th>
<th>files</th><th>timings</th></tr></thead>
<tbody>
{chr(10).join(rows)}
</tbody>
</table>
</body>
</html>
"""
