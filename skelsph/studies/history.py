"""Accuracy and speed across commits: a history of builds, one record per (commit, machine, tier).

Every ``skelsph report`` (and ``skelsph history record FILE``) adds its summary to
``<dir>/history.jsonl`` (default ``reports/history`` of the folder it runs in): the commit, the machine
(CPU model, core count, platform: records from different machines are never compared), the tier, and
for every case its verdict, each metric's value and verdict, its wall time and particle-steps per second.
A second record of the same commit, machine and tier replaces the first. ``skelsph history run COMMIT ...``
builds the history of older commits the way asv does: each commit is checked out into a temporary git
worktree and its own code runs ``skelsph validate`` on the chosen cases (with this environment's
libraries); a commit that cannot run them is recorded with its error. ``skelsph history`` (no
subcommand) writes ``history.html``: per machine, a table of commits against cases (verdict, worst
margin, wall time), the changes from one commit to the next beyond the report's thresholds, one figure
per case of every metric (its gate dashed), its wall time and particle-steps per second over the
commits, and the report's throughput rows, each step beyond its threshold circled in red. Each record
carries the suite's version and whether the tree was modified (its commit then ends in + and the
hash of the changes).
"""

from __future__ import annotations

import datetime
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

HISTORY_FILE = "history.jsonl"
METRIC_CHANGE = 0.10  # as the report's regression flags (skelsph.report.page.METRIC_CHANGE)
TIME_CHANGE = 0.25


def default_dir() -> Path:
    return Path("reports") / "history"


def machine() -> dict:
    """The machine a record was measured on; ``id``: 12 hex digits of the rest."""
    from skelsph.output import cpu_model

    m = {"cpu": cpu_model(), "cpu_count": os.cpu_count(), "system": platform.system(), "python": platform.python_version()}
    m["id"] = hashlib.sha256(json.dumps(m, sort_keys=True).encode()).hexdigest()[:12]
    return m


def _value(m):
    return m.get("value") if isinstance(m, dict) else m


def entry_from_summary(summary: dict, commit: str | None = None, tier: str | None = None,
                       commit_date: str | None = None, version: str | None = None) -> dict:
    """One history record from a report's summary.json or a validate run's validation.json."""
    from skelsph.output import working_tree

    prov = summary.get("provenance", {})
    tree = None
    if not commit:  # the summary's commit (a report's), else this tree's; a modified tree's carries its diff's hash
        tree = working_tree()
        commit = prov.get("commit") or tree["commit"]
        if tree["dirty"] and commit == tree["commit"]:
            commit = f"{commit}+{tree['diff_sha256']}"
        else:
            tree = None
    cases = {}
    for name, c in summary.get("cases", {}).items():
        metrics = {}
        for k, m in (c.get("metrics") or {}).items():
            tol = m.get("tolerance") if isinstance(m, dict) else None
            metrics[k] = {"value": _value(m), "passed": m.get("passed") if isinstance(m, dict) else None,
                          **({"tolerance": tol} if tol else {})}
        cases[name] = {"passed": c.get("passed"), "wall_seconds": c.get("wall_seconds"), "variant": c.get("variant"),
                       "particle_steps_per_second": c.get("particle_steps_per_second"), "metrics": metrics}
    throughput = {f"{r['label']} {r['implementation']} ({r.get('threads', 1)} threads)": r["fluid_particle_steps_per_second"]
                  for r in (summary.get("performance") or {}).get("rows", []) if "fluid_particle_steps_per_second" in r}
    return {"commit": commit or prov.get("commit") or "unknown",
            "commit_date": commit_date or _commit_date(commit.split("+")[0] if commit else None),
            "recorded": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "tier": tier or prov.get("tier") or summary.get("tier") or "coarse",
            "version": version or (prov.get("versions") or {}).get("skelsph") or _this_version(),
            "dirty": bool(tree and tree.get("dirty")) or "+" in str(commit or ""),
            "machine": machine(), "cases": cases, "throughput": throughput,
            # the build's calibration unit and budget verdict (skelsph.studies.calibration): its phases in units
            "calibration_unit_seconds": (summary.get("calibration") or {}).get("unit_seconds"),
            "budget": {k: v for k, v in (summary.get("budget") or {}).items() if k != "phases"} or None}


def _this_version() -> str:
    from skelsph import __version__

    return __version__


def _commit_date(commit: str | None) -> str | None:
    if not commit or commit == "unknown":
        return None
    try:
        out = subprocess.run(["git", "show", "-s", "--format=%cI", commit], capture_output=True, text=True, timeout=10)
        return out.stdout.strip() or None
    except (OSError, subprocess.SubprocessError):
        return None


def load(history_dir: Path) -> list[dict]:
    path = Path(history_dir) / HISTORY_FILE
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def record(entry: dict, history_dir: Path) -> Path:
    """Add ``entry`` (replacing one of the same commit, machine and tier); the file is rewritten whole
    through a temporary file, so an interrupted write leaves the previous history."""
    history_dir = Path(history_dir)
    history_dir.mkdir(parents=True, exist_ok=True)
    key = (entry["commit"], entry["machine"]["id"], entry["tier"])
    kept = [e for e in load(history_dir) if (e["commit"], e["machine"]["id"], e["tier"]) != key]
    kept.append(entry)
    kept.sort(key=lambda e: (e.get("commit_date") or e["recorded"], e["recorded"]))
    path = history_dir / HISTORY_FILE
    tmp = path.with_suffix(".tmp")
    tmp.write_text("".join(json.dumps(e, sort_keys=True) + "\n" for e in kept))
    tmp.replace(path)
    return path


def run_commits(commits: list[str], cases: list[str], history_dir: Path, tier: str = "coarse",
                variant: str = "numba", repo: Path | None = None) -> list[dict]:
    """Record ``cases`` at each commit, run by that commit's own code (a git worktree of it)."""
    repo = Path(repo or ".").resolve()
    entries = []
    for commit in commits:
        sha = subprocess.run(["git", "-C", str(repo), "rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}"],
                             capture_output=True, text=True).stdout.strip()
        if not sha:
            raise ValueError(f"{commit!r} is not a commit of {repo}")
        with tempfile.TemporaryDirectory(prefix="skelsph-history-") as tmp:
            tree, out = Path(tmp) / "tree", Path(tmp) / "out"
            subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(tree), sha],
                           check=True, capture_output=True)
            try:
                env = {**os.environ, "PYTHONPATH": str(tree)}
                cmd = [sys.executable, "-m", "skelsph", "validate", *cases, "--tier", tier, "--no-frames",
                       "--variant", variant, "--out", str(out)]
                print(f"history: {sha[:12]}: {' '.join(cmd[1:])}", file=sys.stderr)
                proc = subprocess.run(cmd, cwd=tree, env=env, capture_output=True, text=True)
                summary_file = out / "validation.json"
                ver = subprocess.run([sys.executable, "-c", "import skelsph; print(skelsph.__version__)"], cwd=tree,
                                     env=env, capture_output=True, text=True).stdout.strip() or "unknown"
                if summary_file.exists():
                    entry = entry_from_summary(json.loads(summary_file.read_text()), commit=sha, tier=tier, version=ver)
                else:
                    tail = (proc.stderr or proc.stdout).strip().splitlines()[-3:]
                    entry = {**entry_from_summary({"cases": {}}, commit=sha, tier=tier, version=ver), "error": " | ".join(tail)}
            finally:
                subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(tree)], capture_output=True)
        entry["how"] = f"skelsph validate {' '.join(cases)} --variant {variant} (the commit's own code)"
        record(entry, history_dir)
        entries.append(entry)
    return entries


def changes(previous: dict, current: dict) -> list[dict]:
    """What moved between two records of the same machine and tier: verdict flips, metric changes beyond
    METRIC_CHANGE, wall time growth beyond TIME_CHANGE."""
    out = []
    for case, cur in current["cases"].items():
        prev = previous["cases"].get(case)
        if prev is None:
            out.append({"case": case, "what": "case", "change": "new"})
            continue
        if prev["passed"] is not None and cur["passed"] is not None and prev["passed"] != cur["passed"]:
            out.append({"case": case, "what": "verdict", "change": "now passes" if cur["passed"] else "now FAILS"})
        for name, m in cur["metrics"].items():
            p = prev["metrics"].get(name)
            if p is None:
                continue
            if p.get("passed") is not None and m.get("passed") is not None and p["passed"] != m["passed"]:
                out.append({"case": case, "what": name, "change": "now passes" if m["passed"] else "now FAILS"})
                continue
            if not _finite(m["value"]) or not _finite(p["value"]):
                continue
            rel = (m["value"] - p["value"]) / max(abs(p["value"]), 1e-12)
            if abs(rel) > METRIC_CHANGE and abs(m["value"] - p["value"]) > 1e-9:
                out.append({"case": case, "what": name, "change": f"{p['value']:.4g} -> {m['value']:.4g} ({100 * rel:+.0f} %)"})
        pw, cw = prev.get("wall_seconds"), cur.get("wall_seconds")
        if _finite(pw) and _finite(cw) and pw > 0 and cw / pw - 1 > TIME_CHANGE:
            out.append({"case": case, "what": "wall time", "change": f"{pw:.1f} -> {cw:.1f} s ({100 * (cw / pw - 1):+.0f} %)"})
    for label, cur_t in (current.get("throughput") or {}).items():
        prev_t = (previous.get("throughput") or {}).get(label)
        if _finite(prev_t) and _finite(cur_t) and cur_t > 0 and prev_t / cur_t - 1 > TIME_CHANGE:
            out.append({"case": "throughput", "what": label,
                        "change": f"{prev_t:.3g} -> {cur_t:.3g} fluid particle-steps/s ({100 * (cur_t / prev_t - 1):+.0f} %)"})
    return out


def _flagged(values: list, limit: float) -> list[bool]:
    """Steps whose relative change from the previous finite value exceeds ``limit``."""
    out, last = [], None
    for v in values:
        moved = _finite(v) and _finite(last) and abs(v - last) > 1e-9 and abs(v - last) / max(abs(last), 1e-12) > limit
        out.append(bool(moved))
        if _finite(v):
            last = v
    return out


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and math.isfinite(v)


def _worst_margin(case: dict) -> float | None:
    """The smallest margin of the case's gated metrics, relative to each bound (as the report's)."""
    worst = None
    for m in case["metrics"].values():
        tol, v = m.get("tolerance"), m["value"]
        if not tol or not _finite(v):
            continue
        for key, sign in (("max", 1.0), ("min", -1.0)):
            bound = tol.get(key)
            if bound is None:
                continue
            margin = sign * (bound - v) / max(abs(bound), 1e-12)
            worst = margin if worst is None else min(worst, margin)
    return worst


def history_page(history_dir: Path, out: Path | None = None, draw: tuple[str, str] | None = None) -> Path:
    """Write history.html and its figures into ``out`` (default: the history folder). ``draw``: a
    (machine id, tier): only that group's figures are drawn (a report draws its own machine's and tier's;
    the other groups keep their tables, and ``skelsph history`` draws them all). A figure costs about a
    second, one per case and group (docs/notes/constants.md)."""
    from html import escape

    from skelsph.plotting import pyplot

    history_dir = Path(history_dir)
    out = Path(out or history_dir)
    out.mkdir(parents=True, exist_ok=True)
    entries = load(history_dir)
    groups: dict[tuple, list[dict]] = {}
    for e in entries:
        groups.setdefault((e["machine"]["id"], e["tier"]), []).append(e)
    plt = pyplot()
    html = ["<!doctype html><meta charset='utf-8'><title>skelsph history</title>",
            "<style>body{font-family:sans-serif;margin:2em}td,th{border:1px solid #ccc;padding:2px 6px;font-size:12px}"
            "table{border-collapse:collapse}.FAIL{background:#fdd}.pass{background:#dfd}</style>",
            "<h1>Accuracy and speed across commits</h1>",
            f"<p>{len(entries)} records in {HISTORY_FILE}. Records from different machines or tiers are never "
            f"compared. Changes flagged: a verdict that flips, a metric that moves by more than {100 * METRIC_CHANGE:.0f} %, "
            f"a run slower by more than {100 * TIME_CHANGE:.0f} % (these machines are shared and noisy).</p>"]
    for (mid, tier), es in groups.items():
        html += _group_table(mid, tier, es)
        if draw is not None and (mid, tier) != tuple(draw):
            html.append("<p>Figures for this machine and tier are drawn by <code>skelsph history</code>.</p>")
            continue
        cases = sorted({c for e in es for c in e["cases"]})
        for c in cases:
            name = _case_figure(plt, es, c, out / f"history_{mid}_{tier}_{c}.png")
            html.append(f"<h3>{escape(c)}</h3><img src='{name}' alt='{escape(c)} over commits'>")
        name = _throughput_figure(plt, es, out / f"history_{mid}_{tier}_throughput.png")
        if name:
            html.append(f"<h3>Throughput</h3><img src='{name}' alt='throughput over commits'>")
    path = out / "history.html"
    path.write_text("\n".join(html))
    return path


def _group_table(mid: str, tier: str, es: list[dict]) -> list[str]:
    """The HTML of one (machine, tier) group: its heading, the verdict table (newest first) and the
    changes flagged from one commit to the next."""
    from html import escape

    m = es[-1]["machine"]
    html = [f"<h2>{escape(m['cpu'])}, {m['cpu_count']} cores, {escape(m['system'])} (machine {mid}), "
            f"tier {escape(tier)}</h2>"]
    cases = sorted({c for e in es for c in e["cases"]})
    html.append("<table><tr><th>commit</th><th>date</th>" + "".join(f"<th>{escape(c)}</th>" for c in cases) + "</tr>")
    for e in reversed(es):
        row = [f"<td>{escape(e['commit'][:12])}{' (modified)' if e.get('dirty') else ''} {escape(str(e.get('version', '')))}</td><td>{escape(str(e.get('commit_date') or e['recorded'])[:19])}</td>"]
        for c in cases:
            r = e["cases"].get(c)
            if r is None:
                row.append("<td>-</td>")
                continue
            verdict = "pass" if r["passed"] else "FAIL"
            wm = _worst_margin(r)
            wall = f"{r['wall_seconds']:.0f} s" if _finite(r.get("wall_seconds")) else ""
            row.append(f"<td class='{verdict}'>{verdict}{'' if wm is None else f' {100 * wm:+.0f} %'} {wall}</td>")
        if e.get("error"):
            row.append(f"<td>{escape(e['error'])}</td>")
        html.append("<tr>" + "".join(row) + "</tr>")
    html.append("</table><h3>Changes from one commit to the next</h3><ul>")
    for prev, cur in zip(es, es[1:]):
        for ch in changes(prev, cur):
            html.append(f"<li>{escape(cur['commit'][:12])}: {escape(ch['case'])} {escape(ch['what'])}: {escape(ch['change'])}</li>")
    html.append("</ul>")
    return html


def _panel(ax, es: list[dict], title: str, ys: list, limit: float, bounds=()) -> None:
    """One quantity over the group's commits; the steps beyond ``limit`` ringed red, gates dashed."""
    x = list(range(len(es)))
    labels = [e["commit"][:7] + ("*" if e.get("dirty") else "") for e in es]
    ys = [y if _finite(y) else float("nan") for y in ys]
    ax.plot(x, ys, "o-", ms=3)
    for k, hit in enumerate(_flagged(ys, limit)):
        if hit:
            ax.plot(x[k], ys[k], "o", ms=9, mfc="none", mec="red", mew=1.5)
    for bound in bounds:
        ax.axhline(bound, color="r", ls="--", lw=0.8)
    ax.set_title(title, fontsize=8)
    ax.set_xticks(x, labels, rotation=60, fontsize=6)
    ax.tick_params(axis="y", labelsize=7)


def _case_figure(plt, es: list[dict], case: str, path: Path) -> str:
    """Every metric of ``case`` (and its wall time and throughput) over the group's commits; the file name."""
    rows = [(e["cases"].get(case) or {}) for e in es]
    metrics = sorted({k for r in rows for k in r.get("metrics", {})})
    panels = metrics + ["wall_seconds", "particle_steps_per_second"]
    ncol = min(len(panels), 6)
    nrow = -(-len(panels) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(2.9 * ncol, 2.5 * nrow), squeeze=False)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    for ax, k in zip(axes.ravel(), panels):
        if k in ("wall_seconds", "particle_steps_per_second"):
            _panel(ax, es, k, [r.get(k) for r in rows], TIME_CHANGE)
            continue
        tol = next((r["metrics"][k].get("tolerance") for r in reversed(rows)
                    if r.get("metrics", {}).get(k, {}).get("tolerance")), None) or {}
        bounds = [b for b in (tol.get("max"), tol.get("min")) if b is not None]
        _panel(ax, es, k + (" (gated)" if bounds else ""), [r.get("metrics", {}).get(k, {}).get("value") for r in rows],
               METRIC_CHANGE, bounds)
    fig.suptitle(f"{case}: each metric, its gate (dashed) and the steps beyond the thresholds (red)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path.name


def _throughput_figure(plt, es: list[dict], path: Path) -> str | None:
    """The report's throughput measurements over the group's commits; the file name (None: none recorded)."""
    labels_t = sorted({k for e in es for k in (e.get("throughput") or {})})
    if not labels_t:
        return None
    fig, axes = plt.subplots(1, len(labels_t), figsize=(3.2 * len(labels_t), 2.6), squeeze=False)
    for ax, k in zip(axes[0], labels_t):
        _panel(ax, es, k, [(e.get("throughput") or {}).get(k) for e in es], TIME_CHANGE)
    fig.suptitle("throughput (fluid particle-steps per second, the report's measurement)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path.name
