"""Generate docs/cases.md (every case key, from the schema) and docs/metrics.md (every metric, from the
validators' glossary) before `mkdocs build` (Makefile: make docs)."""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).parent


def cell(text) -> str:
    """A markdown table cell: pipes escaped, one line."""
    return str(text).replace("|", "\\|").replace("\n", " ")


def _param_rows(table: dict) -> list[str]:
    rows = []
    for key, p in table.items():
        from reference.params import REQUIRED

        default = "required" if p.default is REQUIRED else f"`{p.default!r}`"
        choices = ", ".join(map(str, p.choices)) if getattr(p, "choices", None) else ""
        rows.append(f"| `{key}` | {p.kind} | {cell(p.unit or '')} | {cell(default)} | {cell(choices)} | {cell(p.doc or '')} |")
    return rows


def cases_page() -> str:
    from reference.effects import EFFECTS
    from skelsph.case import EOS_SCHEMA, SCHEMA, available_cases

    head = "| key | type | unit | default | choices | meaning |\n|---|---|---|---|---|---|"
    out = ["# Case files", "", "A case is a TOML file (`skelsph/cases/`, or any path). Every key below is checked when the case",
           "loads; a wrong key, type or value is an error naming the file, the key and the value. Generated from",
           "the schema (`skelsph/case.py`) and each effect's parameters (`reference/effects/`).", ""]
    for section, table in SCHEMA.items():
        out += [f"## [{section}]", "", head, *_param_rows(table), ""]
    out += ["## fluid.eos", ""]
    for name, table in EOS_SCHEMA.items():
        out += [f"### type = \"{name}\"", "", head, *_param_rows(table), ""]
    out += ["## [[effects]]", "", "Each effect: `type = \"NAME\"` and its parameters.", ""]
    for name, cls in sorted(EFFECTS.items()):
        doc = (cls.__module__ and __import__(cls.__module__, fromlist=["x"]).__doc__ or "").strip().splitlines()
        out += [f"### {name}", "", doc[0] if doc else "", "", head, *_param_rows(cls.parameters), ""]
    out += ["## The built-in cases", "", "| case | file |", "|---|---|"]
    out += [f"| `{p.stem}` | `{p.relative_to(p.parents[1]) if p.parent.name != 'cases' else p.name}` |" for p in available_cases()]
    return "\n".join(out) + "\n"


def metrics_page() -> str:
    from skelsph.validators import VALIDATORS
    from skelsph.validators.glossary import METRICS, SCHEMA_VERSION

    out = ["# Metrics", "", f"Every metric a validator reports, with its unit and meaning (metrics.json schema {SCHEMA_VERSION}",
           "carries both, and the gate in words, beside each value). Generated from `skelsph/validators/glossary.py`.", "",
           "| metric | unit | meaning | validators |", "|---|---|---|---|"]
    users: dict[str, list[str]] = {}
    for v in VALIDATORS.values():
        for m in v.metrics:
            from skelsph.validators.glossary import describe

            key = next((k for k in METRICS if k == m), None) or next(
                (k for k in METRICS if k.endswith(">") and m.startswith(k.split("<")[0]) and describe(m) == METRICS[k]), m)
            users.setdefault(key, []).append(v.name)
    for key, (unit, meaning) in METRICS.items():
        out.append(f"| `{cell(key)}` | {cell(unit)} | {cell(meaning)} | {', '.join(sorted(set(users.get(key, []))))} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    (HERE / "cases.md").write_text(cases_page())
    (HERE / "metrics.md").write_text(metrics_page())
    print("wrote docs/cases.md, docs/metrics.md")
