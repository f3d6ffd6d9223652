"""MkDocs hooks (mkdocs.yml `hooks:`): what the site generates at build time, so that it
cannot drift from the code.

- index.md: README.md, its links into docs/ made site-relative.
- scenario-fields.md: every field of cobra_drake/config/schema.py with type, default and
  doc (cobra_drake.config.fields reads the schema's source).
- commands.md: each `cobra-drake` subcommand's --help, from the argparse parsers.
- api/: one page per public module of cobra_drake (mkdocstrings), grouped by layer.
- notebooks/: the executed copy of every notebooks/*.ipynb (tools/notebook_copies.py).
- benchmarks.md: the tables of benchmarks/results/*.json.
- recordings/paper_tumble.html: the paper scenario's Meshcat recording (`make demo`),
  embedded in tumbling.md.

A page asks for generated text with a line `<!-- generated: NAME -->`. Whatever is missing
(an unknown NAME, a notebook without a current executed copy, no recording) is logged as a
warning, which `mkdocs build --strict` turns into a failure.
"""

import argparse
import html
import json
import logging
import os
import re
import sys
from pathlib import Path

from mkdocs.plugins import event_priority
from mkdocs.structure.files import File
from mkdocs.utils import get_relative_url

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tools"))

import notebook_copies  # noqa: E402  (tools/ is not a package)

log = logging.getLogger("mkdocs.hooks.cobra_drake")

PACKAGE = ROOT / "cobra_drake"
RESULTS = ROOT / "benchmarks" / "results"
RECORDING = ROOT / "out" / "paper_tumble" / "recording.html"  # `make demo` writes it
RECORDING_URI = "recordings/paper_tumble.html"
MARKER = re.compile(r"^<!-- generated: ([a-z-]+) -->$", re.MULTILINE)

# The package's folders in the order of their layers (tests/test_architecture.py).
LAYERS = [
    "errors",
    "constants",
    "kinematics",
    "config",
    "robot",
    "systems",
    "station",
    "run",
    "analysis",
    "studies",
    "cli",
]


# ----------------------------------------------------------------------------- modules


def public_modules() -> list[str]:
    """Dotted names of every module of cobra_drake whose name has no leading underscore
    (packages by their __init__), in layer order."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        if any(p.startswith("_") for p in parts):
            continue
        found.append(".".join(parts))

    def rank(name: str):
        parts = name.split(".")
        top = parts[1] if len(parts) > 1 else ""
        return (LAYERS.index(top) if top in LAYERS else -1 if not top else len(LAYERS), name)

    return sorted(found, key=rank)


def api_uri(module: str) -> str:
    return f"api/{module}.md"


def api_page(module: str) -> str:
    return f"# `{module}`\n\n::: {module}\n    options:\n      show_root_heading: false\n"


def api_index(modules: list[str]) -> str:
    lines = [
        "# API reference",
        "",
        "One page per public module, from its docstrings, in the order of the layers "
        "(a module imports only from its own layer or lower ones; "
        "see [Layout and the run path](../architecture.md)).",
        "",
        "| module | what |",
        "|---|---|",
    ]
    for module in modules:
        lines.append(f"| [`{module}`]({module}.md) | {first_line(module)} |")
    return "\n".join(lines) + "\n"


def first_line(module: str) -> str:
    """The first sentence of a module's docstring, read without importing it."""
    import ast

    parts = module.split(".")
    path = ROOT.joinpath(*parts).with_suffix(".py")
    if not path.exists():
        path = ROOT.joinpath(*parts, "__init__.py")
    doc = ast.get_docstring(ast.parse(path.read_text())) or ""
    text = " ".join(doc.split())
    sentence = re.split(r"(?<=\.)\s", text, maxsplit=1)[0]
    if len(sentence) > 160:
        sentence = sentence[:157].rsplit(" ", 1)[0] + " ..."
    return sentence.replace("|", "\\|")


def api_nav(modules: list[str]) -> list:
    """Overview, the top-level modules, then one section per subpackage."""
    nav = [{"Overview": "api/index.md"}]
    groups: dict[str, list] = {}
    for module in modules:
        parts = module.split(".")
        if len(parts) <= 2 and not (PACKAGE / parts[-1]).is_dir():
            nav.append({module: api_uri(module)})
        else:
            groups.setdefault(parts[1], []).append({module: api_uri(module)})
    nav += [{group: pages} for group, pages in groups.items()]
    return nav


# ----------------------------------------------------------------------------- notebooks


def notebook_title(path: Path) -> str:
    import nbformat

    for cell in nbformat.read(path, as_version=4).cells:
        if cell.cell_type == "markdown":
            for line in cell.source.splitlines():
                if line.startswith("# "):
                    return line[2:].strip()
    return path.stem


# ----------------------------------------------------------------------------- config


def on_config(config):
    """Fills the nav's placeholders `notebooks/` and `api/`."""
    modules = public_modules()
    notebooks = [{notebook_title(p): f"notebooks/{p.name}"} for p in notebook_copies.sources()]

    def fill(items):
        for item in items:
            if isinstance(item, dict):
                for key, value in item.items():
                    if value == "api/":
                        item[key] = api_nav(modules)
                    elif value == "notebooks/":
                        item[key] = notebooks
                    elif isinstance(value, list):
                        fill(value)

    fill(config["nav"])
    config["watch"] += [str(p) for p in (ROOT / "README.md", PACKAGE, RESULTS, ROOT / "notebooks")]
    return config


@event_priority(100)  # before mkdocs-jupyter wraps the notebooks and mkdocstrings reads pages
def on_files(files, config):
    def add(uri: str, content: str | None = None, path: Path | None = None):
        if content is not None:
            files.append(File.generated(config, uri, content=content))
        else:
            files.append(File.generated(config, uri, abs_src_path=str(path)))

    add("index.md", front_page())
    modules = public_modules()
    add("api/index.md", api_index(modules))
    for module in modules:
        add(api_uri(module), api_page(module))
    for source in notebook_copies.sources():
        copy = notebook_copies.current_copy(source)
        if copy is None:
            log.warning(
                f"notebooks/{source.name} has no executed copy matching its source: run "
                "`make test` or `make notebooks` (or `python tools/notebook_copies.py`)"
            )
            copy = source
        add(f"notebooks/{source.name}", path=copy)
    if RECORDING.exists():
        add(RECORDING_URI, path=RECORDING)
    else:
        log.warning(f"{RECORDING.relative_to(ROOT)} is missing: run `make demo` first")
    return files


def on_page_markdown(markdown, page, config, files):
    def replace(match):
        name = match.group(1)
        if name not in GENERATORS:
            log.warning(f"{page.file.src_uri}: unknown generated block '{name}'")
            return match.group(0)
        return GENERATORS[name](page)

    return MARKER.sub(replace, markdown)


# ----------------------------------------------------------------------------- pages


def front_page() -> str:
    """README.md with its links into docs/ made relative to the site's root."""
    text = (ROOT / "README.md").read_text()
    return re.sub(r"\]\(docs/", "](", text)


def scenario_fields(page) -> str:
    from cobra_drake.config.fields import class_doc, scenario_fields

    lines = []
    for f in scenario_fields():
        if f.group is not None:
            depth = f.path.count(".") + 2
            lines += ["", f"{'#' * min(depth, 4)} `{f.path}`", ""]
            doc = class_doc(f.group)
            if doc:
                lines += [" ".join(doc.split()), ""]
            lines += ["| field | type | default | doc |", "|---|---|---|---|"]
            continue
        name = f.path.rsplit(".", 1)[-1]
        if "." not in f.path:  # top-level scalars come first, under their own heading
            if not lines:
                lines += [
                    "## Top level",
                    "",
                    "| field | type | default | doc |",
                    "|---|---|---|---|",
                ]
            name = f.path
        lines.append(f"| `{name}` | `{f.type_name}` | `{f.default}` | {cell(f.doc)} |")
    return "\n".join(lines).strip() + "\n"


def cell(text: str) -> str:
    return html.escape(" ".join(text.split()), quote=False).replace("|", "\\|")


def value_cell(v) -> str:
    """A results value for a table cell: text (a message, a mutant's diff) as code, so
    Markdown reads none of it."""
    if isinstance(v, str) and v:
        return "`" + " ".join(v.split()).replace("`", "'").replace("|", "\\|") + "`"
    return cell(number(v))


def command_reference(page) -> str:
    os.environ["COLUMNS"] = "100"  # argparse wraps the help at the terminal's width
    from cobra_drake.cli.main import build_parser

    parser = build_parser()
    parser.prog = "cobra-drake"
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    lines = ["```text", parser.format_help().rstrip(), "```"]
    for name, subparser in sub.choices.items():
        lines += ["", f"### `cobra-drake {name}`", "", "```text"]
        lines += [subparser.format_help().rstrip(), "```"]
    return "\n".join(lines) + "\n"


def paper_recording(page) -> str:
    # The iframe is raw HTML (relative to the page's URL); the link is Markdown, which
    # MkDocs checks and rewrites (relative to the page's source).
    url = get_relative_url(RECORDING_URI, page.url)
    link = get_relative_url(RECORDING_URI, page.file.src_uri)
    return (
        f'<iframe src="{url}" title="Meshcat recording of the paper scenario" '
        'style="width:100%; height:520px; border:1px solid #ccc"></iframe>\n\n'
        f"[Open the recording on its own page]({link}) (a self-contained file: it plays "
        "offline).\n"
    )


def flat(prefix: str, value):
    if isinstance(value, dict):
        for k, v in value.items():
            yield from flat(f"{prefix}.{k}" if prefix else k, v)
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for i, v in enumerate(value):
            yield from flat(f"{prefix}[{i}]", v)
    else:
        yield prefix, value


def number(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, list):
        return ", ".join(number(x) for x in v)
    return str(v)


def percent(v) -> str:
    return "" if v is None else f"{100 * v:.2f} %"


def convergence_table(results: dict) -> list[str]:
    """Per contact model and setting: relative errors against the finest setting."""
    lines = []
    for model, data in results.get("models", {}).items():
        ref = data["reference"]
        fastest = data.get("fastest_within_tolerance") or {}
        fastest = (
            f"{fastest['scheme']} {number(fastest['setting'])} ({number(fastest['wall_time'])} s)"
            if fastest
            else "none"
        )
        lines += [
            "",
            f"**{model}** (reference: {ref.get('scheme', '')} {number(ref.get('setting'))}; "
            f"fastest within {percent(results.get('tolerance'))}: {fastest})",
            "",
            "| scheme | setting | distance | spin | 5 ms impact | wall (s) |",
            "|---|---|---|---|---|---|",
        ]
        for s in data["settings"]:
            e = s.get("relative_error") or {}
            if s.get("error"):
                error = cell(s["error"])
                lines.append(f"| {s['scheme']} | {number(s['setting'])} | {error} | | | |")
                continue
            lines.append(
                f"| {s['scheme']} | {number(s['setting'])} | {percent(e.get('downhill_distance'))} "
                f"| {percent(e.get('mean_spin_rate'))} | {percent(e.get('peak_normal_L10_5ms'))} "
                f"| {number(s['wall_time'])} |"
            )
    return lines


def speed_table(results: dict) -> list[str]:
    """Wall time of 10 s and where a step's time goes."""
    lines = [
        "",
        "| diagram | wall (s) | realtime factor |",
        "|---|---|---|",
        f"| full | {number(results.get('full_diagram_wall_s'))} | "
        f"{number(results.get('full_diagram_realtime_factor'))} |",
        f"| without the observers | {number(results.get('without_observers', {}).get('wall_s'))}"
        f" | {number(results.get('without_observers', {}).get('realtime_factor'))} |",
        f"| bare plant with the posture controller | {number(results.get('bare_plant_wall_s'))}"
        f" | {number(results.get('bare_plant_realtime_factor'))} |",
        "",
        "| part | us/step |",
        "|---|---|",
    ]
    for part, us in results.get("us_per_step", {}).items():
        lines.append(f"| {part.replace('_', ' ')} | {number(us)} |")
    return lines


CURATED = {"convergence": convergence_table, "speed": speed_table}


def benchmark_results(page) -> str:
    lines = []
    for path in sorted(RESULTS.glob("*.json")):
        data = json.loads(path.read_text())
        m = data["machine"]
        name = data["benchmark"]
        lines += [
            "",
            f"### {name}",
            "",
            f"`benchmarks/results/{path.name}`: {data['date']}; {m['cpu']}, {m['cores']} "
            f"cores; Python {m['python']}, drake {m['drake']}"
            f"{'; QUICK settings' if data['quick'] else ''}; took {data['elapsed_s']:.1f} s.",
        ]
        if name in CURATED:
            lines += CURATED[name](data["results"])
        lines += ["", f'??? note "Every number in {path.name}"', ""]
        lines += ["    | quantity | value |", "    |---|---|"]
        lines += [f"    | `{k}` | {value_cell(v)} |" for k, v in flat("", data["results"])]
    return "\n".join(lines).strip() + "\n"


GENERATORS = {
    "scenario-fields": scenario_fields,
    "command-reference": command_reference,
    "paper-recording": paper_recording,
    "benchmark-results": benchmark_results,
}
