"""The hostile-input corpus: generated cases over six families, as plain JSON-able records.

Each case: `id`, `family` (graph, manifest, bvh, store, runtime, cli), `kind` (`api` or `cli`), `files`
(relative path -> text, or a spec the worker expands: `repeat`, `symlink`, `fifo`, `mkdir`, `b64`,
`npz`), `api` + `args` or `argv`, and `expect`: `error` (must be refused), `ok` (must succeed) or `any`
(either, cleanly). Placeholders `{ROOT}`, `{OUTSIDE}`, `{SHARED}`, `{CACHE}` are filled in by the worker.

Left out on purpose (another branch's work, issue 13 deliverables 2, 3 and 5): outputs written over
inputs, `--force`, atomic writes, the content-keyed cache and `validate`'s database checks.
"""

from __future__ import annotations

import base64
from typing import Any, Iterator

FAMILIES = ("graph", "manifest", "bvh", "store", "runtime", "cli")

BIG = "9" * 5000
BAD_FLOATS = [".nan", ".inf", "-.inf", "1e999", BIG, "-" + BIG + ".5"]
ODD_FLOATS = ["1e308", "-1e308", "1e-300", "0", "-5", "0x7fffffffffffffff", '"1.5"', "true", "[1, 2]", "{a: 1}"]

GRAPH = """\
name: g
database: {SHARED}/base.npz
variables:
  speed: {type: float, default: 0.0, range: [0, 10]}
  n: {type: int, default: 0}
  crouch: {type: bool}
  mode: {type: enum, values: [a, b]}
  jump: {type: trigger, expires: 0.5}
  aim: {type: vec2, max_length: 1.0}
initial: idle
states:
  idle: {match: "idle"}
  walk: {match: "walk"}
  run: {match: "run"}
transitions:
  - {from: idle, to: walk, when: "speed > 0.5"}
  - {from: walk, to: run, when: "speed > 2"}
  - {from: [walk, run], to: idle, when: "speed < 0.2"}
  - {from: run, to: walk, when: "speed < 1.5"}
"""

MANIFEST = """\
# yaml-language-server: $schema=database.schema.json
name: m
fps: 30
clips:
  - generated: idle
    tags: {idle: all}
"""

SCENARIO = """\
name: s
duration: 1.0
fps: 30
keys:
  - {t: 0, stick: [0, 1]}
"""


def _case(family: str, name: str, **fields: Any) -> dict[str, Any]:
    fields.setdefault("kind", "api")
    fields.setdefault("expect", "any")
    return {"family": family, "name": name, **fields}


def _graph(text: str, name: str, expect: str = "any", extra: dict[str, Any] | None = None,
           load: bool = False) -> Iterator[dict[str, Any]]:
    files = {"g.yaml": text, **(extra or {})}
    yield _case("graph", name, files=files, api="validate_graph", args={"path": "g.yaml"}, expect=expect)
    if load:
        yield _case("graph", name + "/load", files=files, api="engine_load", args={"path": "g.yaml", "frames": 3},
                    expect=expect)


def _replace(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ---------------------------------------------------------------- graph / guards / includes
GUARDS_BAD = [
    "speed > " + "9" * 400, "n > " + "9" * 5000, "n == -" + "1" * 300, "speed > 1e999", "speed > 1" + "0" * 400 + ".0",
    "n * " + "9" * 100 + " > 1", "n ** 99999 > 1", "2 ** 2 ** 2 ** 99 > n", "9 ** 9 ** 9 > speed",
    "(" * 500 + "speed" + ")" * 500 + " > 1", "not " * 5000 + "crouch", " and ".join(["crouch"] * 20000),
    " + ".join(["speed"] * 20000) + " > 1", "-" * 10000 + "speed > 1", "abs(" * 300 + "speed" + ")" * 300 + " > 1",
    "__import__('os').system('true')", "speed.__class__", "speed[0] > 1", "lambda: 1", "[x for x in speed]",
    "open('/etc/passwd')", "min() > 1", "max(speed) > 1", "abs(speed, speed) > 1", "speed > 'a'", "speed >",
    "", " ", "speed > 1 \x00", "speed > 1 ; import os", "speed if speed else speed", "speed := 1",
    "1 / 0 > speed", "speed / 0 > 1", "n // 0 > 1", "n % 0 > 1", "speed > 0x" + "f" * 300, "speed > 1e-400",
    "mode == " + "'" + "a" * 100000 + "'", "mode == 'c'", "aim > 1", "jump", "jump and crouch", "speed > 1 > 2 > 3",
    "speed is 1", "speed in [1]", "f'{speed}' == 'a'", "speed @ speed", "~n > 1", "n << 5000 > 1", "n >> 1 > 1",
    "\u202espeed > 1", "speed\u00a0> 1", "sp\u0435ed > 1", "true and false", "True", "speed > nan", "speed > inf",
    "speed > .5e" + "9" * 50, "n > 1_000_000", "n > 0b1010", "n > 1j",
]
GUARDS_OK = ["speed > 0.5", "abs(speed - 1) < 0.5 and not crouch", "min(speed, 2) >= 1 or n > 3", "mode == 'a'",
             "n > " + "9" * 15, "speed > 1e-3"]

GRAPH_FLOAT_SITES = [
    ("variables.speed.default", "default: 0.0, range", "default: {v}, range"),
    ("variables.speed.range", "range: [0, 10]", "range: [0, {v}]"),
    ("variables.speed.damping", "range: [0, 10]}", "range: [0, 10], damping: {v}}"),
    ("variables.jump.expires", "expires: 0.5", "expires: {v}"),
    ("variables.aim.max_length", "max_length: 1.0", "max_length: {v}"),
    ("variables.aim.default", "max_length: 1.0}", "max_length: 1.0, default: [{v}, 0]}"),
    ("variables.n.default", "default: 0}", "default: {v}}"),
    ("transition.after", 'when: "speed > 0.5"}', 'when: "speed > 0.5", after: {v}}'),
    ("transition.blend", 'when: "speed > 2"}', 'when: "speed > 2", blend: {halflife: {v}}}'),
    ("search.bias", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {continuing_pose_bias: {v}}}'),
    ("search.threshold", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {selection_threshold: {v}}}'),
    ("search.jump", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {jump_threshold_s: {v}}}'),
    ("search.history", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {reselect_history_s: {v}}}'),
    ("search.margin", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {range_end_margin_s: {v}}}'),
    ("search.favour", 'idle: {match: "idle"}', 'idle: {match: "idle", search: {favour_tags: {walk: {v}}}}'),
    ("weights", 'walk: {match: "walk"}', 'walk: {match: "walk", weights: {trajectory_position: {v}}}'),
]

MONTAGE_GRAPH = _replace(GRAPH, "initial: idle", """\
montages:
  wave:
    segments: [{clip: walk_forward, play_rate: 1.0}]
    blend_in: {time: 0.25}
    blend_out: {time: 0.25}
    play_rate: 1.0
    notifies: [{name: hit, time: 0.5}]
initial: idle""")
MONTAGE_FLOAT_SITES = [
    ("montage.blend_in", "blend_in: {time: 0.25}", "blend_in: {time: {v}}"),
    ("montage.play_rate", "    play_rate: 1.0\n", "    play_rate: {v}\n"),
    ("montage.segment_rate", "play_rate: 1.0}]", "play_rate: {v}}]"),
    ("montage.notify", "time: 0.5}]", "time: {v}}]"),
    ("montage.segment_end", "play_rate: 1.0}]", "play_rate: 1.0, end: {v}}]"),
]


def _yaml_structure() -> Iterator[dict[str, Any]]:
    keys = "\n".join(f"  k{i}: {i}" for i in range(5000))
    merge = f"base: &b\n{keys}\nother:\n  <<: *b\n" + GRAPH
    yield from _graph(merge, "merge-5000-keys", "error")
    chain = "a0: &a0 {x: 1}\n" + "".join(f"a{i}: &a{i}\n  <<: *a{i - 1}\n  y{i}: 1\n" for i in range(1, 400)) + GRAPH
    yield from _graph(chain, "merge-chain-400", "error")
    lol = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi")) + GRAPH
    yield from _graph(lol, "billion-laughs", "error")
    multi_merge = "b: &b {" + ", ".join(f"k{i}: {i}" for i in range(3000)) + "}\n" + "".join(
        f"m{i}:\n  <<: *b\n" for i in range(60)) + GRAPH
    yield from _graph(multi_merge, "merge-3000x60", "error")
    yield from _graph("x: " + "[" * 20000 + "]" * 20000 + "\n" + GRAPH, "deep-flow", "error")
    deep_block = "".join("  " * i + f"k{i}:\n" for i in range(3000)) + "  " * 3000 + "v: 1\n"
    yield from _graph(deep_block, "deep-block", "error")
    yield from _graph(_replace(GRAPH, "name: g", "name: " + BIG), "5000-digit-name", "any")
    yield from _graph(_replace(GRAPH, "name: g", "name: g\n" + BIG + ": 1"), "5000-digit-key", "error")
    yield from _graph(_replace(GRAPH, "name: g", "name: g\nx: " + "1" * 200_000), "200k-digit-scalar", "error")
    yield from _graph(_replace(GRAPH, "name: g", 'name: "' + "a" * 3_000_000 + '"'), "3MB-scalar", "error")
    yield from _graph(_replace(GRAPH, "name: g", "name: g\nmeta:\n" + "".join(f"  k{i}: {i}\n" for i in range(250_000))),
                      "250k-keys", "error")
    yield from _graph(_replace(GRAPH, "name: g", "name: g\nx: [" + "1, " * 300_000 + "1]"), "300k-items", "error")
    yield _case("graph", "30MB-of-comments", files={"g.yaml": {"head": GRAPH, "repeat": "#" * 1023 + "\n", "n": 30_000}},
                api="validate_graph", args={"path": "g.yaml"}, expect="error")
    for i, junk in enumerate(["\x00", "\x07", "\ufeff\ufeff", "\t", "\x1b[31m", "\ud800", "\\ud800", "\u2028"]):
        try:
            junk.encode("utf-8")
            text = _replace(GRAPH, "name: g", f'name: "g{junk}"')
            yield from _graph(text, f"control-char-{i}")
            yield from _graph(_replace(GRAPH, "name: g", f"name: g{junk}x"), f"control-char-plain-{i}")
        except UnicodeEncodeError:
            pass
    bad_utf8 = base64.b64encode(GRAPH.encode() + b"\nx: \xff\xfe\xc3\n").decode()
    yield _case("graph", "bad-utf8", files={"g.yaml": {"b64": bad_utf8}}, api="validate_graph", args={"path": "g.yaml"},
                expect="error")
    utf16 = base64.b64encode(GRAPH.encode("utf-16")).decode()
    yield _case("graph", "utf16", files={"g.yaml": {"b64": utf16}}, api="validate_graph", args={"path": "g.yaml"},
                expect="error")
    for i, text in enumerate(["", "~", "[]", "42", "'x'", "--- a\n--- b\n", "&a *a", "*a", "? [a]\n: b", "!!python/object:os.system x",
                              "!include", "a: !include", "a: !!binary aGk=", "a: !!set {x}", "a: !!omap [x: 1]",
                              "%YAML 1.1\n---\nx: 1", "%TAG ! tag:x,2000:\n---\nx: 1", "a: 2001-01-01", "a: 1:30"]):
        yield from _graph(text, f"odd-doc-{i}", "error")


def _includes() -> Iterator[dict[str, Any]]:
    inc = "  walk: !include {target}\n"
    base = _replace(GRAPH, '  walk: {match: "walk"}\n', inc)
    good = {"walk.yaml": 'match: "walk"\n'}

    def case(name: str, target: str, expect: str, extra: dict[str, Any] | None = None, load: bool = False,
             top: str = "g.yaml", root: str | None = None) -> Iterator[dict[str, Any]]:
        text = base.replace("{target}", target)
        files = {top: text, **good, **(extra or {})}
        # With a root of its own the case is about that root: without it, the plain load may differ.
        plain = "any" if root is not None else expect
        yield _case("graph", "include/" + name, files=files, api="validate_graph", args={"path": top}, expect=plain)
        if load:
            args: dict[str, Any] = {"path": top, "frames": 1}
            if root is not None:
                args["include_root"] = root
            yield _case("graph", "include/" + name + "/load", files=files, api="engine_load", args=args, expect=expect)
        yield _case("graph", "include/" + name + "/cli-graph", kind="cli", files=files,
                    argv=["graph", top, "--format", "mermaid"] + (["--include-root", root] if root else []),
                    expect=expect)

    yield from case("ok", "walk.yaml", "ok", load=True)
    yield from case("ok-subdir", "parts/walk.yaml", "ok", {"parts/walk.yaml": 'match: "walk"\n'})
    yield from case("etc-passwd", "/etc/passwd", "error", load=True)
    yield from case("dev-zero", "/dev/zero", "error", load=True)
    yield from case("dev-urandom", "/dev/urandom", "error")
    yield from case("dev-stdin", "/dev/stdin", "error")
    yield from case("proc-self", "/proc/self/environ", "error")
    yield from case("fifo", "pipe.yaml", "error", {"pipe.yaml": {"fifo": True}}, load=True)
    yield from case("dotdot-secret", "../outside/secret.yaml", "error", load=True)
    yield from case("abs-secret", "{OUTSIDE}/secret.yaml", "error")
    yield from case("abs-inside", "{ROOT}/walk.yaml", "error")
    yield from case("dotdot-inside", "parts/../walk.yaml", "ok", {"parts/x": ""})
    yield from case("symlink-out", "link.yaml", "error", {"link.yaml": {"symlink": "{OUTSIDE}/secret.yaml"}}, load=True)
    yield from case("symlink-in", "link.yaml", "ok", {"link.yaml": {"symlink": "walk.yaml"}})
    yield from case("symlink-dev", "link.yaml", "error", {"link.yaml": {"symlink": "/dev/zero"}})
    yield from case("symlink-dir-out", "d/secret.yaml", "error", {"d": {"symlink": "{OUTSIDE}"}})
    yield from case("symlink-loop", "loop.yaml", "error", {"loop.yaml": {"symlink": "loop.yaml"}})
    yield from case("directory", "parts", "error", {"parts/x.yaml": "a: 1\n"})
    yield from case("nul", '"walk\\0.yaml"', "error")
    yield from case("nul-dotdot", '"walk.yaml\\0/../../outside/secret.yaml"', "error")
    yield from case("empty-name", '""', "error")
    yield from case("missing", "nope.yaml", "error")
    yield from case("home", "~/.bashrc", "error")
    yield from case("url", "http://example.com/x.yaml", "error")
    yield from case("long-name", "a" * 5000 + ".yaml", "error")
    yield from case("deep-name", "/".join(["a"] * 2000) + ".yaml", "error")
    yield from case("binary", "bin.yaml", "error", {"bin.yaml": {"b64": base64.b64encode(bytes(range(256)) * 8).decode()}})
    yield from case("big-include", "big.yaml", "error", {"big.yaml": {"head": 'match: "walk"\n', "repeat": "#" * 1023 + "\n",
                                                                    "n": 20_000}})
    yield from case("self-cycle", "g.yaml", "error")
    yield from case("root-given", "../common/walk.yaml", "ok", {"common/walk.yaml": 'match: "walk"\n'},
                    load=True, top="game/g.yaml", root=".")
    yield from case("root-given-escape", "../../outside/secret.yaml", "error", None, load=True, top="game/g.yaml",
                    root=".")
    yield from case("root-missing", "walk.yaml", "error", None, load=True, root="nowhere")
    yield from case("root-file", "walk.yaml", "error", None, load=True, root="walk.yaml")
    nested = {"walk.yaml": "!include w2.yaml\n", "w2.yaml": "!include ../outside/secret.yaml\n"}
    yield from case("nested-escape", "walk.yaml", "error", nested)
    chain = {f"c{i}.yaml": f"!include c{i + 1}.yaml\n" for i in range(300)}
    chain["c300.yaml"] = 'match: "walk"\n'
    yield from case("chain-300", "c0.yaml", "error", chain)
    fan = {"fan.yaml": "match: walk\nmeta:\n" + "".join(f"  k{i}: !include leaf.yaml\n" for i in range(5000)),
           "leaf.yaml": "x: 1\n"}
    yield from case("fan-out-5000", "fan.yaml", "error", fan)
    tree = {f"t{d}.yaml": "[" + ", ".join([f"!include t{d + 1}.yaml"] * 10) + "]\n" for d in range(6)}
    tree["t6.yaml"] = "x\n"
    yield from case("fan-tree", "t0.yaml", "error", tree)
    yield from case("include-bad-utf8", "bad.yaml", "error", {"bad.yaml": {"b64": base64.b64encode(b"x: \xff\n").decode()}})
    yield from case("include-with-secret-error", "bad2.yaml", "error",
                    {"bad2.yaml": {"symlink": "{OUTSIDE}/secret.yaml"}})
    for i, tag in enumerate(["!include [a.yaml]", "!include {a: b}", "!include 42", "!include ~"]):
        yield from _graph(_replace(GRAPH, '  walk: {match: "walk"}\n', f"  walk: {tag}\n"), f"include/tag-{i}", "error")


def graph_cases() -> Iterator[dict[str, Any]]:
    for i, guard in enumerate(GUARDS_BAD):
        text = _replace(GRAPH, '"speed > 0.5"', '"' + guard.replace("\\", "\\\\").replace('"', '\\"') + '"')
        yield from _graph(text, f"guard-{i}", "any", load=i % 3 == 0)
    for i, guard in enumerate(GUARDS_OK):
        yield from _graph(_replace(GRAPH, '"speed > 0.5"', f'"{guard}"'), f"guard-ok-{i}", "ok", load=True)
    for site, old, new in GRAPH_FLOAT_SITES:
        for v in BAD_FLOATS:
            yield from _graph(_replace(GRAPH, old, new.replace("{v}", v)), f"{site}={v[:12]}", "error",
                              load=v == ".nan")
        for v in ODD_FLOATS:
            yield from _graph(_replace(GRAPH, old, new.replace("{v}", v)), f"{site}={v[:12]}", "any")
    for site, old, new in MONTAGE_FLOAT_SITES:
        for v in BAD_FLOATS + ["-1", "1e308", "0"]:
            yield from _graph(_replace(MONTAGE_GRAPH, old, new.replace("{v}", v)), f"{site}={v[:12]}",
                              "error" if v in BAD_FLOATS else "any", load=v in (".nan", "1e308", "0"))
    yield from _graph(MONTAGE_GRAPH, "montage-ok", "ok", load=True)
    yield from _yaml_structure()
    yield from _includes()
    yield from _graph(GRAPH, "base-ok", "ok", load=True)


# ---------------------------------------------------------------- manifests
MANIFEST_FULL = """\
# yaml-language-server: $schema=database.schema.json
name: m
fps: 30
bvh: {units: auto}
clips:
  - generated: idle
    tags: {idle: all}
    cost_bias: 0.5
  - generated: walk_forward
    tags: {walk: [0, 60]}
    cost_bias: [{value: 0.2, frames: all}]
auto_tags:
  speed: {window_s: 0.5, bands: {slow: [0, 1.0], fast: [1.0, null]}}
  direction: {min_speed: 0.3, half_angle_deg: 45, window_s: 0.5}
  turning: {threshold_deg_s: 40, window_s: 0.5}
  hip_height: {tags: {crouch: {below: 0.85}}, window_s: 0.2}
  airborne: {min_frames: 2}
contacts: {height_threshold: 0.05, speed_threshold: 0.5, hysteresis: 0.01, ground_percentile: 5, ground_window: 1.0}
features:
  - {kind: bone_position, bone: left_foot, weight: 0.75}
  - {kind: trajectory_position, times: [0.33, 0.66, 1.0], weight: 1.0}
clustering: {frames_per_cluster: 256, k: {idle: 2}, seed: 0, max_iterations: 10}
"""
MANIFEST_FLOAT_SITES = [
    ("fps", "fps: 30", "fps: {v}"),
    ("units", "units: auto", "units: {v}"),
    ("cost_bias", "cost_bias: 0.5", "cost_bias: {v}"),
    ("cost_bias.value", "value: 0.2", "value: {v}"),
    ("speed.window", "window_s: 0.5, bands", "window_s: {v}, bands"),
    ("speed.band", "slow: [0, 1.0]", "slow: [0, {v}]"),
    ("direction.min_speed", "min_speed: 0.3", "min_speed: {v}"),
    ("direction.half_angle", "half_angle_deg: 45", "half_angle_deg: {v}"),
    ("turning.threshold", "threshold_deg_s: 40", "threshold_deg_s: {v}"),
    ("hip.below", "below: 0.85", "below: {v}"),
    ("contacts.height", "height_threshold: 0.05", "height_threshold: {v}"),
    ("contacts.speed", "speed_threshold: 0.5", "speed_threshold: {v}"),
    ("contacts.hysteresis", "hysteresis: 0.01", "hysteresis: {v}"),
    ("contacts.percentile", "ground_percentile: 5", "ground_percentile: {v}"),
    ("contacts.window", "ground_window: 1.0", "ground_window: {v}"),
    ("feature.weight", "weight: 0.75", "weight: {v}"),
    ("feature.times", "times: [0.33, 0.66, 1.0]", "times: [{v}]"),
]
MANIFEST_INT_SITES = [
    ("airborne.min_frames", "min_frames: 2", "min_frames: {v}"),
    ("clustering.k", "k: {idle: 2}", "k: {idle: {v}}"),
    ("clustering.fpc", "frames_per_cluster: 256", "frames_per_cluster: {v}"),
    ("clustering.seed", "seed: 0", "seed: {v}"),
    ("clustering.iterations", "max_iterations: 10", "max_iterations: {v}"),
    ("clip.range", "tags: {walk: [0, 60]}", "tags: {walk: [0, {v}]}"),
]
NAMES_BAD = ["../../x", "../x", "/any/dir/x", "{OUTSIDE}/x", "a/b", "a\\\\b", ".", "..", "''", '"x\\0y"', "-x", '" x"',
             "x" * 300, "con:", "a..b/..", '"\\u202ex"', "~/x", "$HOME", "x\u00e9"]
NAMES_OK = ["demo", "my_db", "db-2", "Locomotion.v2"]


def _manifest(text: str, name: str, expect: str = "any", build: bool = False,
              extra: dict[str, Any] | None = None) -> Iterator[dict[str, Any]]:
    files = {"m.yaml": text, **(extra or {})}
    yield _case("manifest", name, files=files, api="load_manifest", args={"path": "m.yaml"}, expect=expect)
    if build:
        yield _case("manifest", name + "/build", files=files, api="build", args={"path": "m.yaml", "playable": True},
                    expect=expect)


def manifest_cases() -> Iterator[dict[str, Any]]:
    yield from _manifest(MANIFEST_FULL, "full-ok", "ok", build=True)
    for site, old, new in MANIFEST_FLOAT_SITES:
        for v in BAD_FLOATS:
            yield from _manifest(_replace(MANIFEST_FULL, old, new.replace("{v}", v)), f"{site}={v[:10]}", "error")
        for v in ["1e308", "-1", "0", "1e-300", "1e7"]:
            yield from _manifest(_replace(MANIFEST_FULL, old, new.replace("{v}", v)), f"{site}={v}", "any",
                                 build=v in ("1e308", "1e7", "1e-300"))
    for site, old, new in MANIFEST_INT_SITES:
        for v in [BIG, "-1", "0", "10000000000", "1.5"]:
            yield from _manifest(_replace(MANIFEST_FULL, old, new.replace("{v}", v)), f"{site}={v[:10]}",
                                 "error" if v in (BIG, "1.5") else "any", build=v in ("0", "10000000000"))
    for i, name in enumerate(NAMES_BAD):
        text = _replace(MANIFEST, "name: m", f"name: {name}")
        yield from _manifest(text, f"name-bad-{i}", "error")
        if i < 5:
            graph = _replace(GRAPH, "database: {SHARED}/base.npz", "database: m.yaml")
            files = {"m.yaml": text, "g.yaml": graph}
            yield _case("manifest", f"name-bad-{i}/engine", files=files, api="engine_load",
                        args={"path": "g.yaml", "db": False}, expect="error")
    for i, name in enumerate(NAMES_OK):
        yield from _manifest(_replace(MANIFEST, "name: m", f"name: {name}"), f"name-ok-{i}", "ok")
    for spec in ["all", "[0, 10]", '"0s..1s"', '"0s..1e999s"', "[0, " + BIG + "]", "[-5, 3]", "[5, 3]", '"x"', "[[0, 1]]"]:
        for field in ("tags: {idle: all}", "exclude: all"):
            text = MANIFEST if field.startswith("tags") else _replace(MANIFEST, "tags: {idle: all}", "tags: {idle: all}\n    exclude: all")
            old = "idle: all}" if field.startswith("tags") else "exclude: all"
            new = f"idle: {spec}}}" if field.startswith("tags") else f"exclude: {spec}"
            yield from _manifest(_replace(text, old, new), f"span-{field[:4]}-{spec[:10]}", "any")
    # Loading does not build (nothing is known excluded yet); the build is refused with D210.
    everything = _replace(MANIFEST, "tags: {idle: all}", "tags: {idle: all}\n    exclude: all")
    yield from _manifest(everything, "exclude-everything", "any")
    yield _case("manifest", "exclude-everything/build", files={"m.yaml": everything}, api="build",
                args={"path": "m.yaml"}, expect="error")
    two = MANIFEST + "  - generated: walk_forward\n    exclude: all\n"
    every = _replace(two, "tags: {idle: all}", "tags: {idle: all}\n    exclude: all")
    yield from _manifest(every, "exclude-every-clip", "any")
    yield _case("manifest", "exclude-every-clip/build", files={"m.yaml": every}, api="build",
                args={"path": "m.yaml"}, expect="error")
    yield from _manifest(two, "exclude-one-clip", "ok", build=True)
    files_bad = ["/etc/passwd", "/dev/zero", "/dev/urandom", "pipe.bvh", "{OUTSIDE}/secret.yaml", "dir", '"a\\0b.bvh"',
                 "missing.bvh", "../outside/*.bvh", "**/*.bvh", "/proc/self/mem", "link.bvh", "big.bvh", "[]"]
    extra = {"pipe.bvh": {"fifo": True}, "dir/x": "", "link.bvh": {"symlink": "/dev/zero"},
             "big.bvh": {"head": "HIERARCHY\n", "repeat": "#" * 1023 + "\n", "n": 600_000}}
    for i, f in enumerate(files_bad):
        text = _replace(MANIFEST, "generated: idle", f"file: {f}")
        yield from _manifest(text, f"file-bad-{i}", "any", build=True, extra=extra)
    yield from _manifest(_replace(MANIFEST, "generated: idle", "file: {SHARED}/base.bvh"), "file-ok", "ok", build=True)
    # load_manifest does not look generated names up (build does; `validate` doing so is issue 13's deliverable 5).
    yield from _manifest(_replace(MANIFEST, "generated: idle", "generated: nope"), "generated-bad", "any")
    yield _case("manifest", "generated-bad/build", files={"m.yaml": _replace(MANIFEST, "generated: idle", "generated: nope")},
                api="build", args={"path": "m.yaml"}, expect="error")
    yield from _manifest(_replace(MANIFEST, "generated: idle", "generated: " + "x" * 100000), "generated-long", "error")
    many = "clips:\n" + "".join("  - generated: idle\n" for _ in range(2000))
    yield from _manifest(_replace(MANIFEST, "clips:\n  - generated: idle\n    tags: {idle: all}\n", many), "2000-clips", "any")
    times = "[" + ", ".join(["0.5"] * 100_000) + "]"
    yield from _manifest(_replace(MANIFEST_FULL, "times: [0.33, 0.66, 1.0]", f"times: {times}"), "100k-times", "error")
    for v in ["1e9", "-1e9", "1e308", "3600", "-3600"]:
        yield from _manifest(_replace(MANIFEST_FULL, "times: [0.33, 0.66, 1.0]", f"times: [0.33, {v}]"),
                             f"times-far-{v}", "any", build=v in ("1e9", "1e308"))


# ---------------------------------------------------------------- BVH
def _bvh(text: str | dict[str, Any], name: str, expect: str = "any", kw: dict | None = None) -> dict[str, Any]:
    return _case("bvh", name, files={"x.bvh": text}, api="bvh", args={"path": "x.bvh", "kw": kw or {}}, expect=expect)


SMALL_BVH = """\
HIERARCHY
ROOT Hips
{
  OFFSET 0 90 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Yrotation Xrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
0 90 1 0 5 0 1 0 0
0 90 2 0 10 0 2 0 0
"""


def bvh_cases() -> Iterator[dict[str, Any]]:
    yield _bvh(SMALL_BVH, "ok", "ok")
    for v in ["1e9", "1e-300", "0", "-1", "nan", "inf", "1e308", BIG, "abc", "1e-9", "1e7", "0x10", "", "3600"]:
        yield _bvh(_replace(SMALL_BVH, "Frame Time: 0.0333333", f"Frame Time: {v}"), f"frame-time={v[:10]}",
                   "error" if v not in ("3600",) else "any")
    for v in ["1000000000000", "-1", BIG, "0", "1e3", "2", "4", "99999999", "abc", "3 3"]:
        yield _bvh(_replace(SMALL_BVH, "Frames: 3", f"Frames: {v}"), f"frames={v[:10]}",
                   "error" if v in ("-1", BIG, "1e3", "abc", "3 3") else "any")
    for v in ["1e308", "1e309", "-1e309", "nan", "NaN", "inf", "-inf", "1e999", BIG, "0x10", "1,5", "1e-400", "--1",
              "1.7976931348623157e308", "4e38", "1e39", "1.0.0", "\x00", "+1", "1_0"]:
        for column in (0, 1, 4, 7):
            rows = SMALL_BVH.split("\n")
            vals = rows[-3].split(" ")
            vals[column] = v
            rows[-3] = " ".join(vals)
            yield _bvh("\n".join(rows), f"value-c{column}={v[:10]}",
                       "ok" if v in ("+1", "1e-400", "1_0") else "error" if v not in ("4e38", "1e39", "1e308") or column < 3
                       else "any")
    for v in ["nan", "inf", "1e308", BIG, "1e39"]:
        yield _bvh(_replace(SMALL_BVH, "OFFSET 0 10 0\n    CHANNELS", f"OFFSET 0 {v} 0\n    CHANNELS"), f"offset={v[:10]}",
                   "error")
    deep = "HIERARCHY\nROOT J0\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n" + "".join(
        f"JOINT J{i}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n" for i in range(1, 5000)) + "}\n" * 5000
    yield _bvh(deep + "MOTION\nFrames: 1\nFrame Time: 0.03\n" + " ".join(["0"] * 15000) + "\n", "deep-5000", "any")
    wide = "HIERARCHY\nROOT J0\n{\n OFFSET 0 0 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n" + "".join(
        f"JOINT J{i}\n{{\n OFFSET 0 1 0\n CHANNELS 3 Zrotation Yrotation Xrotation\n}}\n" for i in range(1, 20000)) + "}\n"
    yield _bvh(wide + "MOTION\nFrames: 1\nFrame Time: 0.03\n" + " ".join(["0"] * 60000) + "\n", "wide-20000", "any")
    muts = [
        ("CHANNELS 3 Zrotation", "CHANNELS 7 Zrotation"), ("CHANNELS 3 Zrotation", "CHANNELS 0 Zrotation"),
        ("CHANNELS 3 Zrotation", "CHANNELS " + BIG + " Zrotation"), ("CHANNELS 3 Zrotation", "CHANNELS -3 Zrotation"),
        ("Zrotation Yrotation Xrotation\n    End", "Zrotation Yrotation Wrotation\n    End"),
        ("JOINT Spine", "JOINT Hips"), ("JOINT Spine", "JOINT " + "S" * 100000), ("JOINT Spine", "JOINT"),
        ("{\n  OFFSET 0 90", "  OFFSET 0 90"), ("}\n}\nMOTION", "}\nMOTION"), ("}\n}\nMOTION", "}\n}\n}\nMOTION"),
        ("HIERARCHY", ""), ("MOTION", ""), ("ROOT Hips", "ROOT"), ("OFFSET 0 90 0", "OFFSET 0 90"),
        ("OFFSET 0 90 0", "OFFSET 0 90 0 0"), ("End Site", "End"), ("Frame Time:", "FrameTime"), ("Frames:", "Frames"),
        ("HIERARCHY", "HIERARCHY\x00"), ("ROOT Hips", "ROOT Hi\x00ps"), ("Hips", "H\u00efps"),
        ("MOTION", "MOTION\nMOTION"), ("ROOT Hips", "ROOT Hips\nROOT Hips2"),
    ]
    for i, (old, new) in enumerate(muts):
        yield _bvh(_replace(SMALL_BVH, old, new), f"structure-{i}", "error" if i not in (21,) else "any")
    for i, raw in enumerate([b"", b" \n\t", b"\xff\xfe\x00\x00", bytes(range(256)) * 40, "HIERARCHY".encode("utf-16"),
                             SMALL_BVH.encode("utf-16"), SMALL_BVH.encode().replace(b"\n", b"\r\n"),
                             SMALL_BVH.encode().replace(b"\n", b"\r"), b"\xef\xbb\xbf" + SMALL_BVH.encode(),
                             SMALL_BVH.encode()[:-30], SMALL_BVH.encode()[:150]]):
        yield _bvh({"b64": base64.b64encode(raw).decode()}, f"raw-{i}", "ok" if i in (6, 8) else "any")
    many_rows = {"head": SMALL_BVH.replace("Frames: 3", "Frames: 200000"), "repeat": "0 90 0 0 0 0 0 0 0\n", "n": 199997}
    yield _bvh(many_rows, "200k-frames", "any")
    long_line = {"head": SMALL_BVH.rstrip("\n") + " ", "repeat": "0 " * 1000, "n": 3000, "tail": "\n"}
    yield _bvh(long_line, "6MB-line", "error")
    for units in ["cm", "m", "cmu", 0.0, -1.0, 1e308, 1e-300, float("nan"), float("inf"), "km"]:
        yield _bvh(SMALL_BVH, f"units={units}", "error" if units in (0.0, -1.0, "km") or units != units
                   or units in (float("inf"),) else "any", kw={"units": units})
    for special in ["/dev/zero", "/dev/urandom", "/dev/null", "/proc/self/environ", "pipe", "dir", "dangling", "loop"]:
        files: dict[str, Any] = {}
        path = special
        if special == "pipe":
            files["x.bvh"] = {"fifo": True}
            path = "x.bvh"
        elif special == "dir":
            files["x.bvh/y"] = ""
            path = "x.bvh"
        elif special == "dangling":
            files["x.bvh"] = {"symlink": "nowhere.bvh"}
            path = "x.bvh"
        elif special == "loop":
            files["x.bvh"] = {"symlink": "x.bvh"}
            path = "x.bvh"
        yield _case("bvh", f"special-{special}", files=files, api="bvh", args={"path": path}, expect="error")
        files2 = dict(files)
        files2["m.yaml"] = _replace(MANIFEST, "generated: idle", f"file: {path}")
        yield _case("bvh", f"special-{special}/build", files=files2, kind="cli", argv=["build", "m.yaml", "-o", "o.npz"],
                    expect="error")
    big = {"head": SMALL_BVH, "repeat": "#" * 1023 + "\n", "n": 1_200_000}
    yield _bvh(big, "1.2GB-junk", "error")


# ---------------------------------------------------------------- stores
STORE_MUTATIONS = [
    "header:fps=0", "header:fps=-1", "header:fps=NaN", "header:fps=Infinity", "header:fps=1e308", "header:fps=1e-300",
    'header:fps="30"', "header:fps=null", "header:fps=true", "header:fps=1e7",
    "header:format_version=2", "header:format_version=null", 'header:format="x"', "header:format=<delete>",
    "header:skeleton=null", "header:skeleton.names=[]", 'header:skeleton.names=["a"]', "header:skeleton.parents=[5]",
    "header:range_names=[]", 'header:range_names=["a"]', "header:range_names=null", "header:tag_names=null",
    'header:tag_names=["x"]', "header:tag_names=" + str([f"t{i}" for i in range(100)]).replace("'", '"'),
    "header:feature_layout=[]", "header:feature_layout=null", "header:feature_layout.0.start=-5",
    "header:feature_layout.0.stop=100000", "header:feature_layout.0.weight=NaN", "header:feature_layout.0.times=[1e308]",
    "header:feature_layout.0.kind=\"nope\"", "header:feature_layout.0=null", "header:skeleton.end_sites={\"x\": 1}",
    "header:clusters=null", "header:clusters={\"k\": -1}",
    "rawheader:not json", "rawheader:[1, 2]", "rawheader:{}", "rawheader:null", "rawheader:" + "[" * 100000,
    'rawheader:{"format": "statematch-motion-database", "format_version": 1}',
    "drop:features", "drop:ranges", "drop:header", "drop:local_rotations", "drop:skeleton_offsets",
    "extra:padding", "extra:../../evil", "extra:features_2",
    "shape:features=[2, 27]", "shape:features=[0, 27]", "shape:ranges=[0, 2]", "shape:ranges=[3, 3]",
    "shape:local_rotations=[1, 1, 4]", "shape:tag_bits=[1]", "shape:skeleton_offsets=[1, 3]", "shape:cost_bias=[]",
    "shape:feature_mean=[1000]", "shape:features=[10, 10, 10]",
    "dtype:features=float64", "dtype:features=int8", "dtype:ranges=float32", "dtype:ranges=int8",
    "dtype:local_rotations=complex64", "dtype:tag_bits=int64", "dtype:excluded=int8", "dtype:features=<U3",
    "nan:features", "nan:local_rotations", "nan:local_positions", "nan:root_positions", "nan:feature_scale",
    "nan:feature_mean", "nan:cost_bias", "nan:skeleton_offsets", "nan:root_velocities", "nan:root_rotations",
    "inf:features", "inf:local_positions", "inf:cost_bias",
    "claim:features=1000000000000", "claim:local_rotations=1000000000000", "claim:padding=1000000000000",
    "claim:ranges=100000000000", "claim:header=1000000000000",
    "object:features", "object:header", "object:padding",
    "ranges:[[0, 1000000]]", "ranges:[[-5, 10]]", "ranges:[[10, 5]]", "ranges:[[0, 0]]", "ranges:[]",
    "ranges:[[0, 9223372036854775807]]", "ranges:[[0, 10], [5, 20]]", "ranges:[[400, 500]]",
    "tagbits:18446744073709551615", "tagbits:0",
    "deflate:all", "bomb", "bomb_known:cost_bias",
    "truncate:0", "truncate:10", "truncate:1000", "truncate:100000", "truncate:300000",
    "raw:not a zip", "raw:PK\x03\x04junk", "raw:" + "\x00" * 100,
]


def store_cases() -> Iterator[dict[str, Any]]:
    yield _case("store", "base-ok", files={"s.npz": {"npz": "header:fps=30"}}, api="store", args={"path": "s.npz"},
                expect="ok")
    for m in STORE_MUTATIONS:
        ok_like = m in ("deflate:all", "tagbits:0") or m.startswith(("header:clusters", "header:feature_layout.0.kind"))
        expect = "any" if ok_like or m.startswith(("header:tag_names=[\"t", "header:fps=1e7")) else "error"
        yield _case("store", m[:60], files={"s.npz": {"npz": m}}, api="store", args={"path": "s.npz"}, expect=expect)
    for i, m in enumerate(["header:fps=0", "claim:features=1000000000000", "bomb", "ranges:[[0, 1000000]]", "nan:features",
                           "extra:padding", "truncate:1000", "raw:junk"]):
        files = {"s.npz": {"npz": m}}
        yield _case("store", f"cli-inspect-{i}", kind="cli", files=files, argv=["inspect", "s.npz"], expect="error")
        files2 = {"s.npz": {"npz": m}, "sc.yaml": SCENARIO}
        yield _case("store", f"cli-run-{i}", kind="cli", files=files2,
                    argv=["run", "--database", "s.npz", "--scenario", "sc.yaml", "--out", "out"], expect="error")
    for special, files in [("fifo", {"s.npz": {"fifo": True}}), ("dir", {"s.npz/x": ""}),
                           ("dev-zero", {"s.npz": {"symlink": "/dev/zero"}}), ("dev-urandom", {"s.npz": {"symlink": "/dev/urandom"}})]:
        yield _case("store", f"special-{special}", files=files, api="store", args={"path": "s.npz"}, expect="error")
        yield _case("store", f"special-{special}/cli", kind="cli", files=files, argv=["inspect", "s.npz"], expect="error")


# ---------------------------------------------------------------- runtime inputs
NAN = float("nan")
INF = float("inf")
RUNTIME_BAD_INPUTS: list[tuple[str, Any]] = [
    ("desired_velocity", (1, 0)), ("desired_velocity", (NAN, 0, 0)), ("desired_velocity", (INF, 0, 0)),
    ("desired_velocity", (1e308, 0, 0)), ("desired_velocity", "abc"), ("desired_velocity", (1, 2, 3, 4)),
    ("desired_velocity", {"x": 1}), ("desired_velocity", 5), ("desired_velocity", ("a", 0, 0)),
    ("path", "north"), ("path", []), ("path", [[NAN, 0, 0]]), ("path", [[INF, 0, 0]]), ("path", [[1e308, 0, 0]]),
    ("path", [[0, 0]]), ("path", [[1, 2, 3], [4, 5]]), ("path", 7), ("path", [["a", 0, 0]]), ("path", [[0, 0, 0]] * 200_000),
    ("stick", (NAN, 0)), ("stick", (INF, 0)), ("stick", (1,)), ("stick", "up"), ("stick", (1e308, 1e308)),
    ("stick", (1, 2, 3)), ("stick", None), ("stick", 1.0), ("stick", ("a", "b")),
    ("camera_yaw", NAN), ("camera_yaw", INF), ("camera_yaw", "x"), ("camera_yaw", None), ("camera_yaw", [1]),
    ("gait", "jog"), ("gait", NAN), ("gait", INF), ("gait", [1]), ("gait", {"a": 1}),
    ("strafe", "yes"), ("camera_yaw", 1e308), ("facing_yaw", NAN), ("facing_yaw", INF), ("facing_yaw", "x"), ("nonsense", 1),
]
RUNTIME_OK_INPUTS: list[tuple[str, Any]] = [
    ("desired_velocity", (1, 0, 0)), ("desired_velocity", None), ("path", [[0, 0, 5], [5, 0, 5]]), ("stick", (0, 1)),
    ("stick", (2, 2)), ("camera_yaw", 1e3), ("gait", "walk"), ("gait", 1.5), ("gait", -5), ("gait", 99),
    ("strafe", True), ("facing_yaw", 1.0), ("camera_yaw", 1e5), ("gait", None), ("desired_velocity", [0.5, 0, 1]),
]
DT_BAD: list[Any] = [NAN, INF, -1.0, -1e-300, "0.1", None, [0.1], 10 ** 400, {"dt": 1}]
DT_ODD: list[Any] = [1e9, 1e300, 1e6, 3600.0, 0.0, 1e-300, True, 5e-324, 10.0, 100.0]


def runtime_cases() -> Iterator[dict[str, Any]]:
    for key, value in RUNTIME_BAD_INPUTS:
        for dt in (1 / 30, 0.0):
            yield _case("runtime", f"input-{key}={str(value)[:20]}/dt{dt:.2f}", api="update",
                        args={"steps": [[1 / 30, {}], [dt, {key: value}], [1 / 30, {key: value}]]}, expect="error")
    for key, value in RUNTIME_OK_INPUTS:
        yield _case("runtime", f"input-ok-{key}={str(value)[:20]}", api="update",
                    args={"steps": [[1 / 30, {key: value}]] * 3}, expect="ok")
    for dt in DT_BAD:
        yield _case("runtime", f"dt-bad={str(dt)[:20]}", api="update", args={"steps": [[1 / 30, {}], [dt, {}]]},
                    expect="error")
    for dt in DT_ODD:
        yield _case("runtime", f"dt-odd={dt}", api="update", args={"steps": [[1 / 30, {}], [dt, {"stick": (0, 1)}],
                                                                                [1 / 30, {}]]}, expect="any")
    graph_inputs: list[tuple[dict[str, Any], str]] = [
        ({"speed": NAN}, "error"), ({"speed": INF}, "error"), ({"speed": "fast"}, "error"), ({"speed": 1e308}, "any"),
        ({"speed": [1]}, "error"), ({"n": 1.5}, "any"), ({"n": 10 ** 400}, "any"), ({"n": NAN}, "error"),
        ({"crouch": 1}, "any"), ({"crouch": "yes"}, "error"), ({"mode": "zzz"}, "error"), ({"mode": 1}, "error"),
        ({"aim": [NAN, 0]}, "error"), ({"aim": [1]}, "error"), ({"aim": "x"}, "error"), ({"aim": [1e308, 1e308]}, "any"),
        ({"jump": "x"}, "any"), ({"nope": 1}, "error"), ({"stick": [NAN, 0]}, "error"), ({"speed": 3.0}, "ok"),
        ({"desired_velocity": [1, 0]}, "error"), ({"path": "north"}, "error"), ({"time_in_state": 5}, "error"),
    ]
    for i, (inputs, expect) in enumerate(graph_inputs):
        yield _case("runtime", f"graph-input-{i}", files={"g.yaml": GRAPH}, api="engine_load",
                    args={"path": "g.yaml", "frames": 3, "inputs": inputs}, expect=expect)
    scen_sites = [("fps", "fps: 30", "fps: {v}"), ("duration", "duration: 1.0", "duration: {v}"),
                  ("t", "t: 0,", "t: {v},"), ("stick", "stick: [0, 1]", "stick: [{v}, 0]")]
    for site, old, new in scen_sites:
        for v in BAD_FLOATS + ["1e-300", "1e12", "1e9", "-1", "0", "1e-9"]:
            text = _replace(SCENARIO, old, new.replace("{v}", v))
            yield _case("runtime", f"scenario-{site}={v[:10]}", files={"sc.yaml": text}, api="scenario",
                        args={"path": "sc.yaml"}, expect="error" if v in BAD_FLOATS else "any")
            if v in ("1e-300", "1e12", "1e-9", "1e9"):
                yield _case("runtime", f"scenario-{site}={v[:10]}/run", files={"sc.yaml": text, "g.yaml": GRAPH},
                            api="run_scenario", args={"path": "sc.yaml", "graph": "g.yaml"}, expect="any")
    rnd = "name: r\nduration: {d}\nfps: 30\nrandom: {{seed: {s}, hold: [{h0}, {h1}]}}\n"
    for d, s, h0, h1 in [(1, 0, 0.5, 3), (1e12, 0, 0.5, 3), (10, 0, 1e-300, 1e-300), (10, 0, 0, 0), (10, BIG, 1, 2),
                         (10, -1, 1, 2), (10, 0, ".nan", 1), (10, 0, 1, ".inf"), (1e6, 0, 1e-6, 1e-6)]:
        text = rnd.format(d=d, s=s, h0=h0, h1=h1)
        yield _case("runtime", f"scenario-random-{str(d)[:6]}-{str(s)[:4]}-{h0}-{h1}", files={"sc.yaml": text},
                    api="scenario", args={"path": "sc.yaml"}, expect="any")
    yield _case("runtime", "scenario-many-keys", files={"sc.yaml": {"head": "name: k\nduration: 10\nkeys:\n",
                                                                    "repeat": "  - {t: 1, stick: [0, 1]}\n", "n": 200_000}},
                api="scenario", args={"path": "sc.yaml"}, expect="any")


# ---------------------------------------------------------------- CLI arguments
def cli_cases() -> Iterator[dict[str, Any]]:
    files = {"g.yaml": GRAPH, "sc.yaml": SCENARIO, "m.yaml": MANIFEST, "exists.txt": "keep\n", "adir/x": ""}

    def cli(name: str, argv: list[str], expect: str = "any", extra: dict[str, Any] | None = None) -> dict[str, Any]:
        return _case("cli", name, kind="cli", files={**files, **(extra or {})}, argv=argv, expect=expect)

    for v in ["1e-9", "1e-300", "0", "-1", "nan", "inf", "-inf", "1e9", "1e308", "abc", "", BIG, "0x10"]:
        yield cli(f"demo-fps={v[:10]}", ["demo", "--fps", v, "--scenario", "sc.yaml", "--out", "o", "--graph", "g.yaml",
                                         "--database", "{SHARED}/base.npz"], "error")
        yield cli(f"run-fps={v[:10]}", ["run", "--database", "{SHARED}/base.npz", "--scenario", "sc.yaml", "--out", "o",
                                        "--fps", v], "error")
    yield cli("run-ok", ["run", "--database", "{SHARED}/base.npz", "--scenario", "sc.yaml", "--out", "o"], "ok")
    yield cli("run-graph-ok", ["run", "--graph", "g.yaml", "--scenario", "sc.yaml", "--out", "o"], "ok")
    yield cli("run-out-file", ["run", "--database", "{SHARED}/base.npz", "--scenario", "sc.yaml", "--out", "exists.txt"],
              "error")
    yield cli("run-out-dev-null", ["run", "--database", "{SHARED}/base.npz", "--scenario", "sc.yaml", "--out", "/dev/null"],
              "error")
    yield cli("run-out-long", ["run", "--database", "{SHARED}/base.npz", "--scenario", "sc.yaml", "--out", "a" * 5000],
              "error")
    yield cli("graph-o-dir", ["graph", "g.yaml", "-o", "adir"], "error")
    yield cli("graph-o-missing-dir", ["graph", "g.yaml", "-o", "no/such/dir/x.md"], "any")
    yield cli("graph-ok", ["graph", "g.yaml"], "ok")
    yield cli("eval-json-dir", ["eval", "--graph", "g.yaml", "--scenario", "sc.yaml", "--json", "adir"], "error")
    for cmd in (["validate"], ["graph"], ["build"], ["inspect"], ["run", "--database"], ["view"], ["eval", "--graph"]):
        for arg in ["nope.yaml", "/dev/zero", "/dev/null", "adir", "", "a" * 5000, "pipe", "/proc/self/mem",
                    "-", "--", "exists.txt"]:
            argv = cmd + [arg]
            if cmd == ["build"]:
                argv += ["-o", "o.npz"]
            # `validate FOLDER` checks the folder's YAML files (none here): success is right too.
            expect = "any" if (cmd == ["validate"] and arg == "adir") else "error"
            yield cli(f"{' '.join(cmd)}-{arg[:12]!r}", argv, expect, {"pipe": {"fifo": True}})
    yield cli("validate-ok", ["validate", "g.yaml"], "ok")
    yield cli("validate-manifest-ok", ["validate", "m.yaml"], "ok")
    yield cli("build-ok", ["build", "m.yaml", "-o", "o.npz"], "ok")
    yield cli("build-o-dir", ["build", "m.yaml", "-o", "adir"], "error")
    yield cli("build-o-dev-full", ["build", "m.yaml", "-o", "/dev/full"], "error")
    yield cli("build-o-proc", ["build", "m.yaml", "-o", "/proc/self/x.npz"], "error")
    for opt in (["--include-root", "nowhere"], ["--include-root", "exists.txt"], ["--include-root", ""],
                ["--include-root", "/"], ["--include-root", "."]):
        for cmd in (["validate", "g.yaml"], ["graph", "g.yaml"]):
            expect = "ok" if opt[1] in (".", "/") else "error"
            yield cli(f"{cmd[0]}-{opt[0]}={opt[1][:8]!r}", cmd + opt, expect)
    for argv in (["--nope"], ["nope"], ["validate"], ["validate", "--format", "xml", "g.yaml"], ["schema", "--nope"],
                 ["demo", "--nope"], ["run"], ["run", "--scenario", "sc.yaml"], ["inspect"], ["build", "m.yaml"],
                 ["view", "--nope"], ["graph", "g.yaml", "--format", "nope"], ["validate", "\udcff"],
                 ["eval"], ["eval", "--graph", "g.yaml"], ["run", "--graph", "g.yaml", "--database", "nope.npz",
                                                           "--scenario", "sc.yaml", "--out", "o"]):
        yield cli(f"argv-{' '.join(argv)[:30]!r}", argv, "error")


def all_cases() -> list[dict[str, Any]]:
    """Every case, with a stable id (family-number)."""
    cases: list[dict[str, Any]] = []
    for family, gen in (("graph", graph_cases), ("manifest", manifest_cases), ("bvh", bvh_cases),
                        ("store", store_cases), ("runtime", runtime_cases), ("cli", cli_cases)):
        for i, case in enumerate(gen()):
            case["id"] = f"{family}-{i:04d}"
            cases.append(case)
    return cases


if __name__ == "__main__":
    from collections import Counter

    print(Counter(c["family"] for c in all_cases()))
