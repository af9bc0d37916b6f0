"""One-page report of one or more run folders: self-contained HTML + Markdown.

    make_report(run_dirs, out="report.html") -> (html_path, md_path)

For every run folder: the run metadata of run.json (scene, status, wall time, steps,
versions, ...), the headline numbers of summary.json if there is one (a flat or nested
mapping name -> value; nested names are joined with '.'), every PNG of the folder (sorted,
file name as caption) and the model parameters used (the scene file text, and the
overlays / --set edits if run.json lists them, and DIR/params_used.yaml, which
protocol runs write).

The HTML embeds the figures as base64 data URIs and uses no external resource; report.md
(next to the HTML) references the figures by relative path.
"""
from __future__ import annotations

import base64
import html
import json
import os
from pathlib import Path

META_KEYS = [("scene", "scene"), ("status", "status"), ("error", "error"), ("started", "started"),
             ("t_end_s", "t_end (s)"), ("t_reached_s", "t reached (s)"), ("wall_time_s", "wall time (s)"),
             ("steps", "steps"), ("rejected_steps", "rejected steps"), ("forced_steps", "forced steps"),
             ("force_evaluations", "force evaluations"), ("jacobians", "jacobians"),
             ("samples", "samples"), ("inputs_sha256", "inputs sha256")]

CSS = """
body{font-family:system-ui,-apple-system,'Segoe UI',Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;padding:0 1em;color:#222;line-height:1.4}
h1{border-bottom:2px solid #ccc}h2{margin-top:2em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.5em 0 1em}td,th{border:1px solid #ccc;padding:.25em .6em;
text-align:left;vertical-align:top;font-size:.92em}th{background:#f3f3f3}
td.num{text-align:right;font-variant-numeric:tabular-nums}
figure{display:inline-block;margin:.5em;vertical-align:top;max-width:100%}
figure img{max-width:100%;border:1px solid #ddd}figcaption{font-size:.85em;color:#555;text-align:center}
pre{background:#f7f7f7;border:1px solid #e2e2e2;padding:.7em;overflow:auto;font-size:.85em;max-height:40em}
.bad{color:#b00;font-weight:bold}.ok{color:#070;font-weight:bold}nav li{margin:.1em 0}
"""


def fmt_value(v) -> str:
    """Numbers to 6 significant digits, ints as ints, lists joined, the rest as str."""
    if isinstance(v, bool) or v is None:
        return str(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(fmt_value(x) for x in v) + "]"
    return str(v)


def flatten(d, prefix="") -> list:
    """Nested mapping -> [(dotted name, value)] in insertion order."""
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            name = f"{prefix}.{k}" if prefix else str(k)
            if isinstance(v, dict):
                out += flatten(v, name)
            else:
                out.append((name, v))
    elif prefix:
        out.append((prefix, d))
    return out


def _read_json(p: Path):
    try:
        return json.loads(p.read_text()), None
    except FileNotFoundError:
        return None, None
    except (OSError, ValueError) as e:
        return None, f"{p.name}: cannot read it ({e})"


def collect_run(run_dir) -> dict:
    """Everything the report shows about one run folder (missing pieces are None / [])."""
    from .viz import resolve_run_file
    d = Path(run_dir)
    info, info_err = _read_json(d / "run.json")
    summary, sum_err = _read_json(d / "summary.json")
    problems = [e for e in (info_err, sum_err) if e]
    if info is None and info_err is None:
        problems.append("run.json: not found")
    info = info or {}
    scene_text, scene_path = None, None
    if info.get("scene"):
        scene_path = resolve_run_file(d, info["scene"])
        if scene_path is None:
            problems.append(f"scene {info['scene']!r}: file not found")
        else:
            try:
                scene_text = scene_path.read_text()
            except OSError as e:
                problems.append(f"scene {scene_path}: cannot read it ({e})")
    overlays = []
    for ov in info.get("overlays") or []:
        p = resolve_run_file(d, ov)
        text = None
        if p is not None:
            try:
                text = p.read_text()
            except OSError:
                pass
        overlays.append((str(ov), text))
    used = d / "params_used.yaml"      # protocol runs: the parameters exactly as simulated
    used_text = used.read_text() if used.is_file() else None
    return {"dir": d, "info": info, "summary": None if summary is None else flatten(summary) or [],
            "pngs": sorted(d.glob("*.png")), "scene_path": scene_path, "scene_text": scene_text,
            "overlays": overlays, "sets": list(info.get("sets") or []), "params_used": used_text,
            "problems": problems}


def _meta_rows(info: dict) -> list:
    rows = [(label, info[k]) for k, label in META_KEYS if k in info]
    known = {k for k, _ in META_KEYS} | {"versions", "inputs", "overlays", "sets", "warnings"}
    rows += [(k, v) for k, v in info.items() if k not in known and not isinstance(v, (dict, list))]
    if info.get("inputs"):
        rows.append(("inputs", ", ".join(map(str, info["inputs"]))))
    if info.get("versions"):
        rows.append(("versions", ", ".join(f"{k} {v}" for k, v in info["versions"].items())))
    if info.get("warnings"):
        rows.append(("warnings", "; ".join(map(str, info["warnings"]))))
    return rows


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _html_table(rows, head=("", "")) -> str:
    e = html.escape
    out = ["<table>", f"<tr><th>{e(head[0])}</th><th>{e(head[1])}</th></tr>"]
    for k, v in rows:
        cls = ' class="num"' if _is_num(v) else ""
        out.append(f"<tr><td>{e(str(k))}</td><td{cls}>{e(fmt_value(v))}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _md_cell(s: str) -> str:
    return s.replace("|", "\\|").replace("\n", " ")


def _md_table(rows, head=("", "")) -> str:
    out = [f"| {head[0]} | {head[1]} |", "|---|---|"]
    out += [f"| {_md_cell(str(k))} | {_md_cell(fmt_value(v))} |" for k, v in rows]
    return "\n".join(out)


def _fence(text: str, lang: str = "") -> str:
    ticks = "```"
    while ticks in text:
        ticks += "`"
    return f"{ticks}{lang}\n{text.rstrip()}\n{ticks}"


def _title(r: dict, i: int) -> str:
    return f"{i + 1}. {r['dir'].name or str(r['dir'])}"


def render_html(runs: list, title: str) -> str:
    e = html.escape
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{e(title)}</title>", f"<style>{CSS}</style></head><body>", f"<h1>{e(title)}</h1>"]
    if len(runs) > 1:
        out.append("<nav><ul>" + "".join(f'<li><a href="#run{i + 1}">{e(_title(r, i))}</a> - '
                                         f'{e(str(r["info"].get("status", "?")))}</li>'
                                         for i, r in enumerate(runs)) + "</ul></nav>")
    for i, r in enumerate(runs):
        info = r["info"]
        status = str(info.get("status", "unknown"))
        cls = "ok" if status == "finished" else "bad"
        out.append(f'<section id="run{i + 1}"><h2>{e(_title(r, i))} '
                   f'<span class="{cls}">[{e(status)}]</span></h2>')
        out.append(f"<p>folder: <code>{e(str(r['dir']))}</code></p>")
        for p in r["problems"]:
            out.append(f'<p class="bad">{e(p)}</p>')
        out.append("<h3>Run</h3>" + _html_table(_meta_rows(info), ("item", "value")))
        if r["summary"] is not None:
            out.append("<h3>Headline numbers (summary.json)</h3>" + _html_table(r["summary"], ("name", "value")))
        if r["pngs"]:
            out.append("<h3>Figures</h3><div>")
            for p in r["pngs"]:
                b64 = base64.b64encode(p.read_bytes()).decode("ascii")
                out.append(f'<figure><img src="data:image/png;base64,{b64}" alt="{e(p.name)}">'
                           f"<figcaption>{e(p.name)}</figcaption></figure>")
            out.append("</div>")
        out.append("<h3>Model parameters</h3>")
        if r["sets"]:
            out.append("<p>--set edits:</p><pre>" + e("\n".join(map(str, r["sets"]))) + "</pre>")
        for name, text in r["overlays"]:
            out.append(f"<p>overlay <code>{e(name)}</code>:</p>")
            out.append(f"<pre>{e(text)}</pre>" if text is not None else '<p class="bad">(file not found)</p>')
        if r["params_used"] is not None:
            out.append(f"<p>parameters as simulated (<code>params_used.yaml</code>):</p>"
                       f"<pre>{e(r['params_used'])}</pre>")
        if r["scene_text"] is not None:
            out.append(f"<p>scene file <code>{e(str(r['scene_path']))}</code>:</p><pre>{e(r['scene_text'])}</pre>")
        else:
            out.append("<p>(scene file not available)</p>")
        out.append("</section>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


def render_markdown(runs: list, title: str, md_dir: Path) -> str:
    out = [f"# {title}", ""]
    for i, r in enumerate(runs):
        info = r["info"]
        out += [f"## {_title(r, i)} [{info.get('status', 'unknown')}]", "", f"folder: `{r['dir']}`", ""]
        out += [f"**{p}**\n" for p in r["problems"]]
        out += ["### Run", "", _md_table(_meta_rows(info), ("item", "value")), ""]
        if r["summary"] is not None:
            out += ["### Headline numbers (summary.json)", "", _md_table(r["summary"], ("name", "value")), ""]
        if r["pngs"]:
            out += ["### Figures", ""]
            for p in r["pngs"]:
                rel = Path(os.path.relpath(p.resolve(), md_dir.resolve())).as_posix()
                out += [f"![{p.name}]({rel.replace(' ', '%20')})", "", f"*{p.name}*", ""]
        out += ["### Model parameters", ""]
        if r["sets"]:
            out += ["--set edits:", "", _fence("\n".join(map(str, r["sets"]))), ""]
        for name, text in r["overlays"]:
            out += [f"overlay `{name}`:", "", _fence(text, "yaml") if text is not None else "(file not found)", ""]
        if r["params_used"] is not None:
            out += ["parameters as simulated (`params_used.yaml`):", "", _fence(r["params_used"], "yaml"), ""]
        if r["scene_text"] is not None:
            out += [f"scene file `{r['scene_path']}`:", "", _fence(r["scene_text"], "yaml"), ""]
        else:
            out += ["(scene file not available)", ""]
    return "\n".join(out).rstrip() + "\n"


def make_report(run_dirs, out="report.html", title: str | None = None):
    """Write the HTML report and its Markdown version (same folder and stem: report.html ->
    report.md). Returns (html_path, md_path)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    runs = [collect_run(d) for d in run_dirs]
    title = title or ("finger-sim report: " + ", ".join(r["dir"].name or str(r["dir"]) for r in runs))
    out.write_text(render_html(runs, title))
    md = out.with_suffix(".md")            # report.html -> report.md
    if md == out:
        md = out.with_name(out.name + ".md")
    md.write_text(render_markdown(runs, title, md.parent))
    return out, md
