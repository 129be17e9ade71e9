"""The site's generated references, built from the code when Sphinx runs (a Sphinx
extension) so that they cannot go stale:

* every configuration key (:func:`config_keys`): walked from the ``Config`` dataclass
  and the parameter dataclasses it embeds; the type from the type hints, the default
  from ``Config()``, the unit and the sentence from the comment written beside the field
  in its source, the allowed range or values from the validators' own error messages
  (each numeric, string and list key is set to a few values the validators may reject,
  through ``config_from_data``, and what they say about that key is kept);
* every ``redres`` command and flag (:func:`cli_reference_markdown`), from the argparse
  parser of ``redres.experiments.cli``.

A page asks for a reference with a marker line, replaced before MyST parses the page:
``<!-- generated: config-keys -->`` and ``<!-- generated: cli -->``. The functions are
plain Python: ``tests/end_to_end/test_docs_reference.py`` holds them against ``redres config`` and
``redres --help``.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import re
import tempfile
import textwrap
import tokenize
import types
import typing
import warnings
from dataclasses import dataclass
from pathlib import Path

MARKERS = {
    "<!-- generated: config-keys -->": lambda: config_reference_markdown(),
    "<!-- generated: cli -->": lambda: cli_reference_markdown(),
    "<!-- generated: summary-keys -->": lambda: summary_reference_markdown(),
    "<!-- generated: logs-columns -->": lambda: logs_reference_markdown(),
    "<!-- generated: ingredients -->": lambda: ingredients_reference_markdown(),
}

# ---------------------------------------------------------------- config keys


@dataclass
class KeyDoc:
    """One configuration key: ``dotted`` as it is written (``obstacles[].shape`` for a
    field of a list's entries), its YAML type, default (YAML text), unit (the ``[...]``
    its comment starts with), what the validators allow, and its comment."""

    dotted: str
    type: str
    default: str
    unit: str
    allowed: str
    text: str
    section: str


def _is_schema(tp) -> bool:
    from redres.diagrams.config import is_config_schema

    return is_config_schema(tp)


def _schema_fields(schema) -> list[tuple[str, object]]:
    from redres.diagrams.config import config_fields

    return list(config_fields(schema).items())


def _type_text(tp) -> str:
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin is list:
        return f"list of {_type_text(args[0])}"
    if origin is dict:
        return f"map of name to {_type_text(args[1])}"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_text(a) for a in args)
    if tp is type(None):
        return "null"
    return {float: "number", int: "integer", bool: "bool", str: "string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _comments(cls) -> dict[str, str]:
    """Field name -> the comment lines directly above the field and beside it, joined
    (the comment style of the project's parameter dataclasses)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    by_line: dict[int, str] = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            by_line[tok.start[0]] = tok.string.lstrip("#").lstrip(":").strip()
    lines = source.splitlines()
    body = ast.parse(source).body[0].body
    out = {}
    for node in body:
        if not isinstance(node, ast.AnnAssign) or not isinstance(node.target, ast.Name):
            continue
        above = []
        n = node.lineno - 1
        while n >= 1 and lines[n - 1].strip().startswith("#"):
            above.insert(0, by_line[n])
            n -= 1
        beside = [by_line[i] for i in range(node.lineno, node.end_lineno + 1) if i in by_line]
        beside = [c for c in beside if not c.startswith("fmt:")]
        out[node.target.id] = " ".join(above + beside).strip()
    return out


_UNIT = re.compile(r"^\[([^\]]+)\]\s*")


def _unit_and_text(comment: str) -> tuple[str, str]:
    m = _UNIT.match(comment)
    if m:
        return m.group(1), comment[m.end() :].strip()
    return "", comment


def _drake_doc(schema, name: str) -> str:
    doc = getattr(getattr(schema, name, None), "__doc__", "") or ""
    doc = " ".join(doc.split())
    return doc if doc and not doc.startswith("DEPRECATED") else ""


def _yaml_text(value) -> str:
    import yaml

    if value is None:
        return "null"
    text = yaml.safe_dump(value, default_flow_style=True, width=10**6).strip()
    return text.removesuffix("\n...").removesuffix("...").strip()


def _walk(schema, data, prefix: str, section: str | None, out: list[KeyDoc]) -> None:
    """Append a KeyDoc for every leaf of ``schema``; ``data``: its defaults as YAML data;
    ``section``: the top-level key (None at the top: each field's own name)."""
    comments = _comments_with_bases(schema) if dataclasses.is_dataclass(schema) else {}
    top = section
    for name, tp in _schema_fields(schema):
        section = top or name
        dotted = f"{prefix}{name}"
        value = data.get(name) if isinstance(data, dict) else None
        args = typing.get_args(tp)
        inner = [a for a in args if _is_schema(a)]
        unit, text = _unit_and_text(comments.get(name, ""))
        if not text and not dataclasses.is_dataclass(schema):
            text = _drake_doc(schema, name) or f"Drake's `{schema.__name__}.{name}`"
        if _is_schema(tp):
            _walk(tp, value or {}, f"{dotted}.", section, out)
            continue
        if len(inner) == 1 and type(None) in args:  # an optional section: path
            out.append(
                KeyDoc(
                    dotted,
                    f"{inner[0].__name__} or null",
                    "null",
                    unit,
                    "",
                    text or "unset by default",
                    section,
                )
            )
            defaults = _defaults_of(inner[0])
            _walk(inner[0], defaults, f"{dotted}.", section, out)
            continue
        if typing.get_origin(tp) is list and args and _is_schema(args[0]):  # obstacles
            out.append(
                KeyDoc(
                    dotted,
                    f"list of {args[0].__name__}",
                    _yaml_text(value),
                    unit,
                    "",
                    text,
                    section,
                )
            )
            _walk(args[0], _defaults_of(args[0]), f"{dotted}[].", section, out)
            continue
        out.append(KeyDoc(dotted, _type_text(tp), _yaml_text(value), unit, "", text, section))


def _defaults_of(schema) -> dict:
    import yaml
    from pydrake.common.yaml import yaml_dump_typed

    return yaml.safe_load(yaml_dump_typed(schema())) or {}


def _base_data(dotted: str, csv: Path) -> dict:
    """The smallest configuration under which the validators look at ``dotted``: a path
    for ``path.*``, an obstacle for ``obstacles[].*``, the method whose own section it is
    for ``controller.<method>.*``."""
    from redres.systems.peers import METHODS

    data: dict = {}
    parts = dotted.split(".")
    if parts[0] == "path":
        data["path"] = {"file": str(csv), "scale": 0.001}
    if parts[0] == "obstacles[]":
        data["obstacles"] = [{"name": "probe", "size": [0.01], "xyz": [5.0, 5.0, 5.0]}]
    if parts[0] == "controller" and len(parts) > 2 and parts[1] in METHODS:
        data["controller"] = {"method": parts[1]}
    return data


def _set(data: dict, dotted: str, value) -> dict:
    import copy

    data = copy.deepcopy(data)
    parts = dotted.split(".")
    at = data
    for part in parts[:-1]:
        if part == "obstacles[]":
            at = data["obstacles"][0]
        else:
            at = at.setdefault(part, {})
    at[parts[-1]] = value
    return data


def _probes(key: KeyDoc) -> list:
    t = key.type
    if t.startswith("map"):
        return []
    if t.startswith("list of number") or t.startswith("list of integer"):
        return [[], [-1.0, -1.0, -1.0], [0.0, 0.0, 0.0]]
    values: list = []
    if "number" in t or "integer" in t:
        values += [-1, 0, 10**9] if "integer" in t and "number" not in t else [-1.0, 0.0, 1e9]
    if "string" in t and not t.startswith(("list", "map")):
        values.append("?")
    return values


_SAID = re.compile(r"^(?P<key>[\w.\[\]]+)(?: \([^)]*\))? = .*?: (?P<what>.+)$")


def _allowed(key: KeyDoc, csv: Path) -> str:
    """What the validators say about ``key``, from the messages of the values they reject."""
    from redres.diagrams.config import ConfigError, config_from_data

    base = _base_data(key.dotted, csv)
    name = key.dotted.replace("[]", "[0]")
    said: list[str] = []
    for value in _probes(key):
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                config_from_data(_set(base, key.dotted, value), "probe")
        except ConfigError as e:
            message = str(e).removeprefix("probe: ")
            m = _SAID.match(message)
            if not m or not (m["key"] == name or m["key"].startswith(name + "[")):
                continue
            what = re.sub(r",? got -?\d+$", "", m["what"]).strip()
            what = what.removeprefix("must be ").removeprefix("must ")
            if what == "a finite number":
                continue
            if m["key"] != name:  # an entry of a list: plate.size[0]
                what = f"each entry {what}"
            if what not in said:
                said.append(what)
        except Exception:  # noqa: BLE001 -- a probe the validators do not anticipate
            continue
    return "; ".join(said)


def config_keys() -> list[KeyDoc]:
    """Every key of a run's configuration, in the order ``redres config`` prints the
    sections, with its type, default, unit, allowed values and comment."""
    from redres.diagrams.config import Config, config_to_dict

    defaults = config_to_dict(Config())
    unique: list[KeyDoc] = []
    _walk(Config, defaults, "", None, unique)
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "probe.csv"
        csv.write_text("0,0\n10,0\n10,10\n")  # a 10 mm corner, well on the plate
        for k in unique:
            k.allowed = _allowed(k, csv)
    return unique


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _code(text: str) -> str:
    return f"`{text}`" if text else ""


_SECTION_TEXT = {
    "arm": "The arm: its description, frames, joints held fixed, tool and start posture "
    "(`diagrams/config.py`, `ArmConfig`).",
    "lissajous": "The paper's curve on the plate (`LissajousParameters`, "
    "`systems/lissajous_reference.py`).",
    "plate": "The working plate P and its motion (`PlateConfig`, `PlateMotionParameters`).",
    "controller": "The controller: the QP's gains, bounds, weights, its solver, collision "
    "rows (`ControllerConfig`, `systems/qp_controller.py`; `CollisionParameters`), as a "
    "run's `RunControllerConfig`, whose `method` may also name a peer, with the peers' "
    "own sections (`systems/peers/parameters.py`).",
    "simulation": "How long, in which mode and with which steps (`SimulationConfig`); "
    "`simulation.simulator` is Drake's own `SimulatorConfig`.",
    "recording": "The Meshcat recording (`RecordingConfig`).",
    "obstacles": "Obstacles near the arm, a list (`ObstacleParameters`, "
    "`systems/obstacles.py`); `obstacles[].KEY` is a key of each entry.",
    "path": "Your own path, CSV or SVG (`PathParameters`, `systems/path_reference.py`); "
    "unset: the Lissajous curve.",
}


def config_reference_markdown(keys: list[KeyDoc] | None = None) -> str:
    """The keys as Markdown tables, one section each."""
    keys = config_keys() if keys is None else keys
    lines: list[str] = []
    sections: list[str] = []
    for k in keys:
        if k.section not in sections:
            sections.append(k.section)
    for section in sections:
        lines += [f"## `{section}`", "", _SECTION_TEXT.get(section, ""), ""]
        lines += ["| key | type [unit] | default | allowed | what |", "|---|---|---|---|---|"]
        for k in keys:
            if k.section != section:
                continue
            kind = f"{k.type} [{k.unit}]" if k.unit else k.type
            cells = [f"`{k.dotted}`", kind, _code(k.default), k.allowed, k.text]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


# ------------------------------------------------------------ the ingredients


def ingredient_classes() -> list[type]:
    """The built-in ingredients and tasks, in the order of the paper's recipe."""
    from redres.systems import ingredients, tasks

    return [
        ingredients.SingularRegionBound, ingredients.TaskTracking,
        ingredients.OrientationCone, ingredients.JointLimits,
        ingredients.CollisionAvoidance, ingredients.TransmissionRatios,
        ingredients.JointVelocityRegulariser, tasks.PlateTask, tasks.PoseTask,
        tasks.PointTask,
    ]  # fmt: skip


def _first_paragraph(doc: str | None) -> str:
    return " ".join(textwrap.dedent(doc or "").strip().split("\n\n")[0].split())


def ingredients_reference_markdown() -> str:
    """Each ingredient and task: its docstring's first paragraph and its ``Config``'s
    fields (type, default, unit and comment, from the dataclass and its source)."""
    lines: list[str] = []
    for cls in ingredient_classes():
        lines += [f"## `{cls.__module__.removeprefix('redres.')}.{cls.__name__}`", ""]
        lines += [_first_paragraph(cls.__doc__), ""]
        config = getattr(cls, "Config", None)
        if config is None:
            lines += ["No settings of its own.", ""]
            continue
        comments = _comments(config)
        hints = typing.get_type_hints(config)
        defaults = config()
        lines += [f"`{cls.__name__}.Config`:", ""]
        lines += ["| field | type [unit] | default | what |", "|---|---|---|---|"]
        for f in dataclasses.fields(config):
            unit, text = _unit_and_text(comments.get(f.name, ""))
            kind = _type_text(hints[f.name])
            kind = f"{kind} [{unit}]" if unit else kind
            value = getattr(defaults, f.name)
            shown = f"{value:.6g}" if isinstance(value, float) else _yaml_text(value)
            cells = [f"`{f.name}`", kind, _code(shown), text]
            lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
        lines.append("")
    return "\n".join(lines)


# ------------------------------------------------------------------ outputs


def summary_keys() -> list[tuple[str, str, str]]:
    """``summary.json``'s keys (dotted), their types and comments, from ``RunSummary``
    and the statistics dataclasses it holds (a ``dict`` field is one key)."""
    from redres.diagrams.summary import RunSummary

    out: list[tuple[str, str, str]] = []

    def walk(schema, prefix: str) -> None:
        comments = _comments_with_bases(schema)
        for name, tp in _schema_fields(schema):
            args = typing.get_args(tp)
            inner = [a for a in args if dataclasses.is_dataclass(a)]
            if dataclasses.is_dataclass(tp) or inner:
                walk(tp if dataclasses.is_dataclass(tp) else inner[0], f"{prefix}{name}.")
                continue
            text = comments.get(name, "")
            if typing.get_origin(tp) is dict or tp is dict:
                kind = "mapping"
            elif type(None) in args and any(a is dict for a in args):
                kind = "mapping or null"
            else:
                kind = _type_text(tp)
            out.append((f"{prefix}{name}", kind, text))

    walk(RunSummary, "")
    return out


def _comments_with_bases(cls) -> dict[str, str]:
    merged: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if dataclasses.is_dataclass(base):
            merged.update(_comments(base))
    return merged


def _unit_of(name: str) -> str:
    for suffix, unit in (("_mm", "mm"), ("_m", "m"), ("_s", "s"), ("_us", "us")):
        if name.endswith(suffix):
            return unit
    return ""


def summary_reference_markdown() -> str:
    """summary.json's keys, a statistics block (``eta0.min``, ``eta0.max``, ...) as one
    row."""
    groups: dict[str, list[tuple[str, str, str]]] = {}
    for dotted, kind, text in summary_keys():
        head, _, rest = dotted.partition(".")
        groups.setdefault(head, []).append((rest, kind, text))
    lines = ["| key | type | what |", "|---|---|---|"]
    for head, entries in groups.items():
        unit = _unit_of(head)
        if len(entries) == 1 and not entries[0][0]:
            _, kind, text = entries[0]
            what = " ".join(x for x in (f"[{unit}]" if unit else "", text) if x)
        else:
            kind = "mapping"
            parts = []
            for rest, _, text in entries:
                sub = _unit_of(rest)
                note = "; ".join(x for x in (f"[{sub}]" if sub else "", text) if x)
                parts.append(f"`{rest}`" + (f" ({note})" if note else ""))
            what = (f"[{unit}] " if unit else "") + ", ".join(parts)
        lines.append("| " + " | ".join(_cell(c) for c in (f"`{head}`", kind, what)) + " |")
    return "\n".join(lines) + "\n"


def _tuple_comments(module, name: str) -> list[tuple[str, str]]:
    """The entries of the tuple ``name`` of ``module`` with the comment beside each."""
    source = inspect.getsource(module)
    by_line = {
        tok.start[0]: tok.string.lstrip("#").strip()
        for tok in tokenize.generate_tokens(io.StringIO(source).readline)
        if tok.type == tokenize.COMMENT
    }
    for node in ast.parse(source).body:
        targets = getattr(node, "targets", None) or [getattr(node, "target", None)]
        if any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return [
                (e.value, by_line.get(e.lineno, ""))
                for e in node.value.elts
                if isinstance(e, ast.Constant)
            ]
    return []


def logs_reference_markdown() -> str:
    """``logs.npz``'s signals and their columns (for the PR2's 7 joints), from
    ``diagrams.builders.column_names``, with the comments of the measures' and the
    status' names."""
    from redres.diagrams.builders import column_names
    from redres.systems import measure_evaluator, qp_controller

    described = dict(_tuple_comments(measure_evaluator, "MEASURE_NAMES"))
    described |= dict(_tuple_comments(qp_controller, "STATUS_NAMES"))
    lines = ["| signal | column | what |", "|---|---|---|"]
    for signal, columns in column_names(7).items():
        if not any(described.get(c) for c in columns):
            names = ", ".join(f"`{c}`" for c in columns)
            lines.append(f"| `{signal}` | {names} | |")
            continue
        for column in columns:
            lines.append(f"| `{signal}` | `{column}` | {_cell(described.get(column, ''))} |")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------ CLI


def _subcommands(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:  # noqa: SLF001 -- argparse has no public walk
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            return dict(action.choices)
    return {}


def _help_of(parser: argparse.ArgumentParser, name: str) -> str:
    for action in parser._actions:  # noqa: SLF001
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for choice in action._choices_actions:  # noqa: SLF001
                if choice.dest == name:
                    return choice.help or ""
    return ""


def _option_row(action: argparse.Action) -> list[str]:
    names = ", ".join(action.option_strings) or action.dest
    if action.nargs == 0:
        form = names
    else:
        metavar = action.metavar or (
            "{" + ",".join(map(str, action.choices)) + "}"
            if action.choices
            else action.dest.upper()
        )
        form = f"{names} {metavar}"
    default = action.default
    if default in (None, False, argparse.SUPPRESS) or default == []:
        default_text = ""
    else:
        default_text = f"`{default}`"
    choices = ", ".join(f"`{c}`" for c in action.choices) if action.choices else ""
    required = "yes" if action.required else ""
    return [f"`{form}`", action.help or "", default_text, choices, required]


def cli_options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
    """The options of ``parser`` (no help, no subcommands)."""
    return [
        a
        for a in parser._actions  # noqa: SLF001
        if not isinstance(a, argparse._HelpAction | argparse._SubParsersAction)  # noqa: SLF001
    ]


def cli_reference_markdown(parser: argparse.ArgumentParser | None = None) -> str:
    """Every command of ``redres`` and its flags, as Markdown."""
    if parser is None:
        from redres.experiments.cli import build_parser

        parser = build_parser()
    lines = [
        "## `redres`",
        "",
        parser.description or "",
        "",
        "| flag | what | default | choices | required |",
        "|---|---|---|---|---|",
    ]
    lines += [
        "| " + " | ".join(_cell(c) for c in _option_row(a)) + " |" for a in cli_options(parser)
    ]
    lines.append("")
    for name, sub in _subcommands(parser).items():
        usage = " ".join(sub.format_usage().split())
        usage = usage.removeprefix("usage: ")
        lines += [
            f"## `redres {name}`",
            "",
            _help_of(parser, name) + ".",
            "",
            "```text",
            usage,
            "```",
            "",
        ]
        options = cli_options(sub)
        if options:
            lines += ["| flag | what | default | choices | required |", "|---|---|---|---|---|"]
            lines += ["| " + " | ".join(_cell(c) for c in _option_row(a)) + " |" for a in options]
            lines.append("")
    return "\n".join(lines)


# ------------------------------------------------------- the @system block of Drake


def system_block(name: str, inputs: list[str], outputs: list[str]) -> str:
    """The ports of a system drawn as Drake's documentation draws them: inputs on the
    left, outputs on the right, the system's name in a box."""
    rows = max(len(inputs), len(outputs), 1)
    width = max(len(name), 8) + 4
    left = max((len(p) for p in inputs), default=0)
    ins = inputs + [""] * (rows - len(inputs))
    outs = outputs + [""] * (rows - len(outputs))
    lines = [" " * (left + 4) + "┌" + "─" * width + "┐"]
    middle = (rows - 1) // 2
    for i, (a, b) in enumerate(zip(ins, outs, strict=True)):
        inside = name.center(width) if i == middle else " " * width
        arrow_in = f"{a:>{left}} ──▶" if a else " " * (left + 4)
        arrow_out = f"├──▶ {b}" if b else "│"
        lines.append(f"{arrow_in}│{inside}{arrow_out}".rstrip())
    lines.append(" " * (left + 4) + "└" + "─" * width + "┘")
    return "\n".join(lines)


def _system_directive():
    import yaml
    from docutils import nodes
    from docutils.parsers.rst import Directive

    class PydrakeSystem(Directive):
        """``.. pydrake_system::`` with a YAML body (``name``, ``input_ports``,
        ``output_ports``), as in Drake's own docstrings."""

        has_content = True

        def run(self):
            spec = yaml.safe_load("\n".join(self.content)) or {}
            text = system_block(
                str(spec.get("name", "")),
                [str(p) for p in spec.get("input_ports") or []],
                [str(p) for p in spec.get("output_ports") or []],
            )
            block = nodes.literal_block(text, text)
            block["classes"].append("pydrake-system")
            return [block]

    return PydrakeSystem


# ------------------------------------------------------------------ Sphinx hook


def _source_read(app, docname, source) -> None:
    for marker, make in MARKERS.items():
        if marker in source[0]:
            source[0] = source[0].replace(marker, make())


def _always_outdated(app, env, added, changed, removed) -> list[str]:
    """The pages with a marker are read again on every build: what they show comes from
    the code, which Sphinx does not watch."""
    out = []
    for docname in env.found_docs:
        path = Path(env.doc2path(docname))
        if path.suffix == ".md" and any(m in path.read_text() for m in MARKERS):
            out.append(docname)
    return out


def setup(app):
    app.connect("source-read", _source_read)
    app.connect("env-get-outdated", _always_outdated)
    app.add_directive("pydrake_system", _system_directive())
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
