"""The docs are tested: their examples load with the project's own loaders, and the references match the code.

Fenced blocks are checked by the HTML comment on the line before the fence:

    <!-- check: graph [file=NAME] -->    a full graph: validated against the demo database, no errors or warnings;
                                         with file=, also written as NAME for the doc's `run` blocks
    <!-- check: manifest -->             a full database manifest: loaded (and built when every clip is generated)
    <!-- check: scenario -->             an input scenario: loaded
    <!-- check: query -->                one tag query per line: each parses and selects frames of the demo database
    <!-- check: query-error -->          one tag query per line: each is rejected with a TagQueryError
    <!-- check: run -->                   Python, run in a scratch folder holding demo.npz and the doc's file= blocks;
                                         the run blocks of one doc share their globals, in order
    <!-- check: invalid -->              YAML shown on purpose as wrong: not parsed

Every other ```yaml block must still parse with the strict loader, and a YAML block that looks like a whole
graph, manifest or scenario must carry its check. The reference pages are compared with the code: every
sub-command and option in docs/cli.md, every authored field in the model pages, every search rule and
character setting with its default in docs/tuning-search.md.
"""

from __future__ import annotations

import dataclasses
import re
import runpy
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
DOCS = REPO_ROOT / "docs"
OWN_DOCS = (
    "README.md",
    "docs/index.md",
    "docs/getting-started.md",
    "docs/authoring-graphs.md",
    "docs/database-manifests.md",
    "docs/tuning-search.md",
    "docs/montages.md",
    "docs/cli.md",
    "docs/distributed.md",
    "docs/play.md",
)

_FENCE = re.compile(r"^(\s*)```(\w*)\s*$")
_CHECK = re.compile(r"^\s*<!--\s*check:\s*([\w-]+)((?:\s+\w+=\S+)*)\s*-->\s*$")
KINDS = ("graph", "manifest", "scenario", "query", "query-error", "run", "invalid")


@dataclass(frozen=True)
class Block:
    doc: str
    line: int  # 1-based line of the opening fence
    lang: str
    check: str | None
    options: dict
    text: str

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"


def read_blocks(rel: str) -> list[Block]:
    """The fenced code blocks of a Markdown file, with the check comment right before each."""
    lines = (REPO_ROOT / rel).read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        lang, start = m.group(2), i
        j = i + 1
        while j < len(lines) and not lines[j].strip().startswith("```"):
            j += 1
        check, options = None, {}
        k = start - 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        if k >= 0:
            c = _CHECK.match(lines[k])
            if c:
                check = c.group(1)
                options = dict(opt.split("=", 1) for opt in c.group(2).split())
        blocks.append(Block(rel, start + 1, lang, check, options, "\n".join(lines[start + 1:j]) + "\n"))
        i = j + 1
    return blocks


ALL_BLOCKS = [b for rel in OWN_DOCS if (REPO_ROOT / rel).is_file() for b in read_blocks(rel)]


def blocks_of(kind: str) -> list:
    found = [b for b in ALL_BLOCKS if b.check == kind]
    return [pytest.param(b, id=b.id) for b in found]


@pytest.fixture(scope="module")
def demo_db():
    """The demo database, built from the packaged manifest (never the user's cache)."""
    from engine.data import demo_manifest_path
    from engine.database.build import build_database

    return build_database(demo_manifest_path())


def test_every_doc_exists_and_has_examples():
    for rel in OWN_DOCS:
        assert (REPO_ROOT / rel).is_file(), f"{rel} is missing"
    kinds = {b.check for b in ALL_BLOCKS}
    for kind in ("graph", "manifest", "query", "run"):
        assert kind in kinds, f"no doc has a `<!-- check: {kind} -->` block"


def test_check_comments_name_known_kinds():
    for b in ALL_BLOCKS:
        assert b.check is None or b.check in KINDS, f"{b.id}: unknown check kind {b.check!r}"


def test_every_yaml_block_parses_and_whole_documents_are_checked():
    from engine.core.yamlio import load_yaml_text

    for b in ALL_BLOCKS:
        if b.lang != "yaml" or b.check == "invalid":
            continue
        data = load_yaml_text(b.text, f"{b.id}").data
        if isinstance(data, dict):
            looks = ("graph" if "states" in data else "manifest" if "clips" in data
                     else "scenario" if "duration" in data else None)
            if looks is not None:
                assert b.check == looks, f"{b.id}: a whole {looks} must be marked `<!-- check: {looks} -->`"


@pytest.mark.parametrize("block", blocks_of("graph"))
def test_graph_examples_validate_against_the_demo_database(block, demo_db, tmp_path):
    from engine.core.diagnostics import render_text
    from engine.graph.compile import compile_report
    from engine.graph.validate import validate_graph_text

    path = tmp_path / block.options.get("file", "example.yaml")
    report = validate_graph_text(block.text, str(path), database=demo_db)
    assert not report.diagnostics, f"{block.id}:\n{render_text(report.diagnostics, report.sources)}"
    compiled = compile_report(report)
    assert compiled.states, block.id


@pytest.mark.parametrize("block", blocks_of("manifest"))
def test_manifest_examples_load(block, tmp_path):
    from engine.database.build import build_database
    from engine.database.manifest import manifest_from_text

    manifest = manifest_from_text(block.text, tmp_path / "manifest.yaml")
    assert manifest.clips, block.id
    if all(c.generated is not None for c in manifest.clips):
        db = build_database(manifest)
        assert db.num_frames > 0
        for clip in manifest.clips:
            for tag in clip.tags:
                assert tag in db.tag_names, f"{block.id}: tag {tag!r} missing from the built database"


@pytest.mark.parametrize("block", blocks_of("scenario"))
def test_scenario_examples_load(block):
    from engine.eval.scenario import parse_scenario

    scenario = parse_scenario(block.text, "doc")
    assert scenario.duration > 0


def _query_lines(block: Block) -> list[str]:
    return [ln.strip() for ln in block.text.splitlines() if ln.strip() and not ln.strip().startswith("#")]


@pytest.mark.parametrize("block", blocks_of("query"))
def test_query_examples_select_frames(block, demo_db):
    lines = _query_lines(block)
    assert lines, block.id
    for query in lines:
        mask = demo_db.frame_mask(query)
        assert mask.any(), f"{block.id}: {query!r} selects no frame of the demo database"


@pytest.mark.parametrize("block", blocks_of("query-error"))
def test_query_error_examples_are_rejected(block, demo_db):
    from engine.core.errors import TagQueryError

    lines = _query_lines(block)
    assert lines, block.id
    for query in lines:
        with pytest.raises(TagQueryError):
            demo_db.frame_mask(query)


_RUN_DOCS = sorted({b.doc for b in ALL_BLOCKS if b.check == "run"})


@pytest.mark.parametrize("doc", _RUN_DOCS)
def test_python_examples_run(doc, demo_db, tmp_path, monkeypatch):
    monkeypatch.setenv("STATEMATCH_CACHE", str(tmp_path / "cache"))
    demo_db.save(tmp_path / "demo.npz")
    blocks = [b for b in ALL_BLOCKS if b.doc == doc]
    for b in blocks:
        if b.check == "graph" and "file" in b.options:
            (tmp_path / b.options["file"]).write_text(b.text, encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for n, b in enumerate(x for x in blocks if x.check == "run"):
        script = tmp_path / f"block_{n}.py"
        script.write_text(b.text, encoding="utf-8")
        try:
            namespace = runpy.run_path(str(script), init_globals=namespace, run_name="__main__")
        except Exception as error:  # noqa: BLE001 - name the block that failed
            raise AssertionError(f"{b.id}: the example raised {type(error).__name__}: {error}") from error


# ---- references match the code ---------------------------------------------------------------------------

def _doc_text(rel: str) -> str:
    return (REPO_ROOT / rel).read_text(encoding="utf-8")


def _subcommands():
    from engine.cli.main import build_parser

    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return action.choices


def _cli_sections() -> dict[str, str]:
    text = _doc_text("docs/cli.md")
    parts = re.split(r"^## `statematch (\w+)`.*$", text, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts), 2)}


def test_cli_reference_documents_every_command_and_option():
    sections = _cli_sections()
    for name, sub in _subcommands().items():
        assert name in sections, f"docs/cli.md has no `## \\`statematch {name}\\`` section"
        body = sections[name]
        for action in sub._actions:
            if action.option_strings == ["-h", "--help"]:
                continue
            if action.option_strings:
                longest = max(action.option_strings, key=len)
                assert f"`{longest}" in body, f"docs/cli.md, statematch {name}: option {longest} is not documented"
            else:
                shown = action.metavar or action.dest
                assert f"`{shown}`" in body, f"docs/cli.md, statematch {name}: argument {shown} is not documented"
    for name in sections:
        assert name in _subcommands(), f"docs/cli.md documents `statematch {name}`, which does not exist"


def test_shell_examples_use_real_commands_and_options(capsys):
    """Every concrete `statematch ...` line of a bash block parses with the real argument parser."""
    import shlex

    from engine.cli.main import build_parser

    checked = 0
    for b in ALL_BLOCKS:
        if b.lang != "bash":
            continue
        for line in b.text.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line.startswith("statematch ") or any(c in line for c in "[|<"):
                continue  # usage synopses with [optional] parts are checked by the reference test
            argv = shlex.split(line)[1:]
            try:
                args = build_parser().parse_args(argv)
            except SystemExit as stop:
                if argv in (["--help"], ["--version"]) or "--help" in argv:
                    continue
                raise AssertionError(f"{b.id}: `{line}` does not parse: {capsys.readouterr().err}") from stop
            assert getattr(args, "func", None), f"{b.id}: `{line}` names no sub-command"
            checked += 1
    assert checked >= 5, "the scan found almost no concrete commands"


def test_readme_cli_table_lists_every_command():
    readme = _doc_text("README.md")
    for name in _subcommands():
        assert re.search(rf"^\| `statematch {name}[ `]", readme, flags=re.M), f"README's CLI table lacks {name}"


def _fields(model) -> list[str]:
    """Field names of a pydantic model (aliases where given) or a dataclass."""
    if dataclasses.is_dataclass(model):
        return [f.name for f in dataclasses.fields(model)]
    return [f.alias or name for name, f in model.model_fields.items()]


def _assert_mentions(rel: str, models) -> None:
    text = _doc_text(rel)
    for model in models:
        for name in _fields(model):
            assert f"`{name}" in text, f"{rel} does not document {model.__name__}.{name}"


def test_graph_fields_are_documented():
    from engine.graph import model as g

    _assert_mentions("docs/authoring-graphs.md", [
        g.Graph, g.FloatVariable, g.IntVariable, g.BoolVariable, g.EnumVariable, g.TriggerVariable,
        g.Vec2Variable, g.MotionState, g.MontageState, g.SearchOverrides, g.MontagePlay, g.NotifyAction,
        g.Transition, g.Blend,
    ])


def test_montage_fields_are_documented():
    from engine.montage import model as mm

    _assert_mentions("docs/montages.md", [mm.MontageSpec, mm.SegmentSpec, mm.SectionSpec, mm.NotifySpec,
                                          mm.NotifyStateSpec, mm.SlotSpec, mm.BlendSpec])
    from engine.montage import curves as mc

    _assert_mentions("docs/montages.md", [mc.CurveSpec, mc.CurveKey])


def test_manifest_fields_are_documented():
    from engine.database import manifest as m

    _assert_mentions("docs/database-manifests.md", [
        m.Manifest, m.ClipEntry, m.CostBias, m.BvhOptions, m.SkeletonOptions, m.AutoTags, m.SpeedRule,
        m.DirectionRule, m.TurnRule, m.HipHeightRule, m.HipBand, m.AirborneRule, m.ContactSettings,
        m.FeatureSpec, m.ClusteringSettings,
    ])


def _default_text(value) -> list[str]:
    """Ways a default may be written in the docs."""
    if isinstance(value, bool):
        return [str(value).lower()]
    if isinstance(value, float):
        out = {f"{value:g}", repr(value), f"{value:.2f}".rstrip("0").rstrip(".")}
        return sorted(out)
    return [str(value)]


def _assert_defaults(text: str, rel: str, obj) -> None:
    """Every scalar field appears as `name` on a line that also shows its default."""
    lines = text.splitlines()
    values = ({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)} if dataclasses.is_dataclass(obj)
              else {name: getattr(obj, name) for name in type(obj).model_fields})
    for name, value in values.items():
        rows = [ln for ln in lines if f"`{name}`" in ln]
        assert rows, f"{rel} does not document {type(obj).__name__}.{name}"
        if isinstance(value, (bool, int, float, str)):
            shown = _default_text(value)
            assert any(any(s in row for s in shown) for row in rows), (
                f"{rel}: {type(obj).__name__}.{name} is documented without its default {value!r}")


def test_search_rules_and_character_settings_are_documented_with_defaults():
    from engine.runtime.settings import CharacterSettings
    from engine.search import BACKENDS, SearchSettings

    rel = "docs/tuning-search.md"
    text = _doc_text(rel)
    character = CharacterSettings()
    # The nested settings objects (intent, simulation, foot locking, ...) are documented too.
    nested = [getattr(character, f.name) for f in dataclasses.fields(character)
              if dataclasses.is_dataclass(getattr(character, f.name))]
    for obj in (SearchSettings(), character, *nested):
        _assert_defaults(text, rel, obj)
    for backend in BACKENDS:
        assert f"`{backend}`" in text, f"{rel} does not describe the {backend} backend"


def test_search_result_fields_are_documented():
    from engine.search import SearchResult

    text = _doc_text("docs/tuning-search.md")
    for f in dataclasses.fields(SearchResult):
        assert f"`{f.name}`" in text, f"docs/tuning-search.md does not document SearchResult.{f.name}"


def test_every_metric_is_explained():
    from engine.eval import metrics

    text = _doc_text("docs/getting-started.md")
    for name in (*metrics.METRIC_NAMES, *getattr(metrics, "EXTRA_METRIC_NAMES", ())):
        assert f"`{name}`" in text, f"docs/getting-started.md does not explain the metric {name}"


def test_montage_event_order_is_the_players():
    from engine.montage.events import END_REASONS, EVENT_TYPES

    text = _doc_text("docs/montages.md")
    shown = ", ".join(f"`{t}`" for t in EVENT_TYPES)
    assert shown in text, f"docs/montages.md must list the event types in the player's order: {shown}"
    for reason in END_REASONS:
        assert f"`{reason}`" in text


_LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_relative_links_resolve():
    for rel in OWN_DOCS:
        base = (REPO_ROOT / rel).parent
        for target in _LINK.findall(_doc_text(rel)):
            if re.match(r"^[a-z]+:", target) or target.startswith("#"):
                continue
            path = target.split("#", 1)[0]
            resolved = (base / path).resolve()
            in_repo = resolved.is_relative_to(REPO_ROOT.resolve())
            assert resolved.exists() or not in_repo, f"{rel}: broken link {target}"
