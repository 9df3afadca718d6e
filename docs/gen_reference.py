"""Generate docs/cases.md (every case key, from the schema), docs/metrics.md (every metric, from the
validators' glossary) and docs/cli.md (every command, from the parser). `mkdocs build` runs this through
its hook (docs/hooks.py), so a plain build of a fresh clone works; `python docs/gen_reference.py` too."""

from __future__ import annotations

import inspect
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
    from skelsph.case import read_case_tables

    out += ["## Inheritance: [case] extends", "", *inspect.cleandoc(read_case_tables.__doc__ or "").splitlines()[2:], "",
            "`skelsph show CASE` prints the resolved case, every key written out. The solver and method twins",
            "(`*_dfsph`, `*_paper`, `taylor_green_plain_2d`) extend their base case this way.", ""]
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


def cli_page() -> str:
    """Every subcommand's --help, as argparse prints it (100 columns)."""
    import os

    from skelsph.cli import build_parser

    os.environ["COLUMNS"] = "100"
    parser = build_parser()
    commands = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    helps = {a.dest: a.help for a in commands._choices_actions}
    out = ["# Command line", "", "`skelsph COMMAND --help` prints the same. Generated from the parser (`skelsph/cli.py`).",
           "Exit codes: 0 passed, 1 a case failed its gates, 2 bad input or a missing extra (nothing is written),",
           "3 a run went wrong (failure.json and the last good state are in its directory), 130 interrupted",
           "(a checkpoint is written; `skelsph run --resume DIR` continues).", "",
           "| command | what it does |", "|---|---|"]
    out += [f"| [`{name}`](#{name}) | {cell(helps.get(name, ''))} |" for name in commands.choices]
    for name, sub in commands.choices.items():
        out += ["", f"## {name}", "", "```text", sub.format_help().rstrip(), "```"]
    return "\n".join(out) + "\n"


PAGES = {"cases.md": cases_page, "metrics.md": metrics_page, "cli.md": cli_page}


def write_pages() -> list[str]:
    """Write every generated page that changed (an unchanged one keeps its time: `mkdocs serve` watches)."""
    written = []
    for name, page in PAGES.items():
        text, path = page(), HERE / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
            written.append(name)
    return written


if __name__ == "__main__":
    print("wrote", ", ".join(f"docs/{n}" for n in write_pages()) or "nothing (every page is current)")
