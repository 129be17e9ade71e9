"""The documentation site's generated references (docs/_ext/redres_reference.py, issue
35) held against what the code prints: every key ``redres config`` prints is on the
configuration reference and none is extra; every command and flag of ``redres --help``
is on the command reference and none is extra; the docstring examples of the library
run; every relative link of the Markdown pages and the README resolves."""

import doctest
import importlib
import importlib.util
import pkgutil
import re
import sys

import pytest
import yaml
from helpers import ROOT

from redres.diagrams.scenario import resolve_scenario
from redres.experiments.cli import build_parser, main

EXT = ROOT / "docs" / "_ext" / "redres_reference.py"


@pytest.fixture(scope="module")
def ref():
    spec = importlib.util.spec_from_file_location("redres_reference", EXT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up there
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def keys(ref):
    return ref.config_keys()


#: Keys whose value is a mapping of names (a joint's, a package's) to values: one key.
MAPPINGS = {"arm.packages", "arm.locked_positions"}


def _flatten(data, prefix=""):
    """The dotted keys of a YAML mapping as ``redres config`` prints it: a list of
    mappings (the obstacles) gives ``NAME[].KEY``; a mapping of names to values
    (``arm.packages``) is one key."""
    out = set()
    for key, value in data.items():
        dotted = f"{prefix}{key}"
        if isinstance(value, dict) and value and dotted not in MAPPINGS:
            out |= _flatten(value, f"{dotted}.")
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for entry in value:
                out |= _flatten(entry, f"{dotted}[].")
        else:
            out.add(dotted)
    return out


def _printed_keys(capsys, *args) -> set[str]:
    assert main(["config", *args]) == 0
    return _flatten(yaml.safe_load(capsys.readouterr().out))


def test_every_key_redres_config_prints_is_on_the_reference_and_none_is_extra(keys, capsys):
    # The default configuration prints `path: null` and `obstacles: []`; the shipped
    # examples with a path and with obstacles print the keys under them.
    printed = (
        _printed_keys(capsys)
        | _printed_keys(capsys, "--config", str(ROOT / "models" / "paths" / "star.yaml"))
        | _printed_keys(capsys, "--config", str(ROOT / "models" / "obstacle_demo.yaml"))
    )
    documented = {k.dotted for k in keys}
    sections = {"path", "obstacles"}  # a row of their own, and their keys below them
    assert printed - documented == set(), "keys redres config prints, not on the reference"
    assert documented - printed - sections == set(), "keys on the reference it never prints"
    assert len(documented) == len(keys), "a key documented twice"


def test_the_key_reference_says_what_the_code_says(keys, ref):
    by = {k.dotted: k for k in keys}
    # The validator's message (check_range(b2, 0, 1, low_open, why=...)):
    assert by["controller.b2"].allowed == "in (0, 1] (the cosine of the cone)"
    assert by["controller.w0"].allowed == "> 0"
    assert by["controller.k1"].allowed == ">= 0"
    assert "one of 0, 1, 2, 'diffik', 'diffik_system', 'pink'" in by["controller.method"].allowed
    assert by["simulation.mode"].allowed == "one of 'kinematic', 'dynamic'"
    # a relation between two keys, checked only in its section's validator:
    assert "< influence_distance" in by["controller.collision.safety_distance"].allowed
    # a section validated only when its method is chosen (controller.method: pink):
    assert by["controller.pink.config_limit_gain"].allowed == "in (0, 1]"
    # the units written beside the fields, the defaults Config() has:
    assert by["controller.k1"].unit == "1/s"
    assert by["controller.control_rate"].unit == "Hz"
    assert by["simulation.duration"].default == "628.3"
    assert by["controller.formulation"].default == "velocity"
    text = ref.config_reference_markdown(keys)
    for k in keys:
        assert f"| `{k.dotted}` |" in text


def test_the_ingredients_reference_lists_every_ingredient_and_setting(ref):
    """Every ingredient and task of the library, and every field of its Config with its
    default and the unit written beside it, are on the generated page."""
    import dataclasses

    from redres.systems import ingredients, tasks
    from redres.systems.ingredients import Ingredient
    from redres.systems.tasks import Task

    text = ref.ingredients_reference_markdown()
    listed = set(ref.ingredient_classes())
    for module, base in ((ingredients, Ingredient), (tasks, Task)):
        public = {
            obj for name, obj in vars(module).items()
            if isinstance(obj, type) and issubclass(obj, base) and obj is not base
            and obj.__module__ == module.__name__ and not name.startswith("_")
        }  # fmt: skip
        assert public <= listed, f"not on the ingredients reference: {public - listed}"
    for cls in listed:
        assert f".{cls.__name__}`" in text
        config = getattr(cls, "Config", None)
        for f in dataclasses.fields(config) if config is not None else ():
            assert f"| `{f.name}` |" in text
    assert "| `position_gain` | number [1/s] | `20` |" in text
    assert "| `safety_distance` | number [m] | `0.02` |" in text


def _help_options(text: str) -> set[str]:
    return set(re.findall(r"(?<![\w+-])(--?[a-z][\w-]*)", text)) - {"-h", "--help"}


def _command_section(markdown: str, command: str) -> str:
    match = re.search(rf"^## `{re.escape(command)}`\n(.*?)(?=^## |\Z)", markdown, re.M | re.S)
    assert match, f"no section for {command}"
    return match.group(1)


def test_every_command_and_flag_of_redres_help_is_on_the_reference(ref):
    parser = build_parser()
    markdown = ref.cli_reference_markdown(parser)
    top = parser.format_help()
    commands = re.findall(r"^    (\w+)\s{2,}\S", top, re.M)
    assert len(commands) >= 8, top
    assert set(re.findall(r"^## `redres (\w+)`", markdown, re.M)) == set(commands)
    subparsers = ref._subcommands(parser)
    for command in commands:
        help_text = subparsers[command].format_help()
        section = _command_section(markdown, f"redres {command}")
        table = "\n".join(line for line in section.splitlines() if line.startswith("| `"))
        listed = {o for row in table.splitlines() for o in _help_options(row.split("|")[1])}
        assert listed == _help_options(help_text.split("\n\n", 1)[1]), command
    assert "--debug" in _command_section(markdown, "redres")


def test_the_system_block_draws_every_port(ref):
    block = ref.system_block("TaskQpController", ["task_state"], ["commanded_velocity", "status"])
    lines = block.splitlines()
    assert "TaskQpController" in block
    assert any("task_state ──▶│" in line for line in lines)
    assert sum("├──▶ " in line for line in lines) == 2


def _library_modules():
    for package in ("redres.systems", "redres.diagrams", "redres.models"):
        pkg = importlib.import_module(package)
        yield package
        for info in pkgutil.iter_modules(pkg.__path__, f"{package}."):
            yield info.name


def test_the_docstring_examples_run():
    ran = 0
    for name in _library_modules():
        module = importlib.import_module(name)
        for test in doctest.DocTestFinder().find(module):
            if not test.examples:
                continue
            result = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS).run(test)
            assert result.failed == 0, test.name
            ran += result.attempted
    assert ran >= 2  # systems.checks.check_range's, at least


_LINK = re.compile(r"(?<!\!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
_INCLUDE = re.compile(r"^```\{include\} (\S+)", re.M)


def _pages():
    docs = ROOT / "docs"
    pages = [p for p in docs.rglob("*.md") if "_build" not in p.parts]
    return [ROOT / "README.md", *sorted(pages)]


@pytest.mark.parametrize("page", _pages(), ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    text = page.read_text()
    text = re.sub(
        r"^```.*?^```",
        lambda m: m.group(0) if "{include}" in m.group(0) else "",
        text,
        flags=re.M | re.S,
    )
    targets = [a or b for a, b in _LINK.findall(text)] + _INCLUDE.findall(text)
    broken = []
    for target in targets:
        if re.match(r"^[a-z]+:", target) or target.startswith("#"):
            continue
        path = target.split("#")[0]
        if path and not (page.parent / path).exists():
            broken.append(target)
    assert broken == [], f"{page.name}: links to nothing: {broken}"


def test_the_summary_reference_has_every_key_of_a_run_s_summary_json(ref):
    """The keys of a summary.json written now (a 0.05 s run: every key is there from the
    first tick), so that a key added to the summary must be documented."""
    from redres.diagrams.config import Config
    from redres.diagrams.run import simulate

    config = Config()
    config.simulation.duration = 0.05
    summary = simulate(resolve_scenario(config)).summary.to_json()
    _check_summary_keys(ref, summary)


def _check_summary_keys(ref, summary: dict) -> None:
    documented = {dotted: kind for dotted, kind, _ in ref.summary_keys()}
    mappings = {k for k, kind in documented.items() if kind.startswith("mapping")}

    def flatten(data, prefix=""):
        out = set()
        for key, value in data.items():
            dotted = f"{prefix}{key}"
            if isinstance(value, dict) and dotted not in mappings:
                out |= flatten(value, f"{dotted}.")
            else:
                out.add(dotted)
        return out

    assert flatten(summary) == set(documented)
    markdown = ref.summary_reference_markdown()
    for head in {k.split(".")[0] for k in documented}:
        assert f"| `{head}` |" in markdown


def test_every_public_system_draws_its_ports():
    """Drake's ``.. pydrake_system::`` block (the ports drawn on the API pages) on every
    public LeafSystem that is not a base of others."""
    from pydrake.systems.framework import Diagram, LeafSystem

    systems = []
    for name in _library_modules():
        module = importlib.import_module(name)
        for attr, obj in vars(module).items():
            if (
                isinstance(obj, type)
                and obj.__module__ == module.__name__
                and not attr.startswith("_")
                and issubclass(obj, LeafSystem | Diagram)
            ):
                systems.append(obj)
    bases = {b for s in systems for b in s.__mro__[1:]}
    concrete = [s for s in systems if s not in bases]
    assert len(concrete) >= 10
    missing = [s.__qualname__ for s in concrete if ".. pydrake_system::" not in (s.__doc__ or "")]
    assert missing == []
