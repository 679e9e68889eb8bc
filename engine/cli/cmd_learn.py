"""`statematch learn DB|MANIFEST -o MODEL.npz [--budget-s S] [--stages ...] [--json OUT]`: train learned
motion matching (decompressor, stepper, projector) on CPU; needs the `learn` extra (torch).

The projector is conditioned on subsets: every frame, plus each tag query of `--graph` (its states'
`match:`) and of `--subsets`. `--json OUT` writes `{"bytes": {"lookup", "decompressor", "learned"},
"components": {...}, "train_s", "stages": {...}}`.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

from engine.core.errors import StatematchError
from engine.learned.train import DEFAULT_BUDGET_S, DEFAULT_ITERATIONS, LearnSettings

_RECIPE = LearnSettings()  # the command line's defaults are the Python API's (one recipe, docs/learned.md)

_STAGES = ("decompressor", "stepper", "projector")


def parse_iterations(items: list[str] | None) -> dict[str, int]:
    """`--iterations` entries (N: every stage; STAGE=N: one; later ones win) over the default caps."""
    caps = dict(DEFAULT_ITERATIONS)
    for item in items or []:
        stage, _, count = item.rpartition("=")
        if stage and stage not in _STAGES:
            raise StatematchError(f"--iterations: unknown stage {stage!r} in {item!r}",
                                  hint=f"stages are: {', '.join(_STAGES)} (e.g. --iterations stepper=3000)")
        try:
            value = int(count)
        except ValueError:
            raise StatematchError(f"--iterations: expected N or STAGE=N, got {item!r}",
                                  hint="e.g. --iterations 1500, or --iterations decompressor=4000 --iterations stepper=3000") from None
        if value < 1:
            raise StatematchError(f"--iterations: expected a whole number >= 1, got {item!r}",
                                  hint="iterations per stage; e.g. --iterations 1500, or --iterations stepper=4000")
        caps.update({stage: value} if stage else {s: value for s in _STAGES})
    return caps


def learn_settings(args: argparse.Namespace, iterations: dict[str, int]) -> LearnSettings:
    """The flags as `LearnSettings` (subsets: every frame only, the graph's are added once it is read); a
    value out of its field's range (engine.learned.settings_rules) is refused naming its flag."""
    from engine.core.settings_check import SettingsError
    from engine.learned.settings_rules import FLAGS, LEARN

    projector_width = args.width if args.projector_width is None else args.projector_width
    try:
        return LearnSettings(
            latent_size=args.latent, compressor_width=args.width, decompressor_width=args.width,
            stepper_width=args.width, projector_width=projector_width, projector_layers=args.projector_layers,
            budget_s={s: float(args.budget_s) for s in _STAGES}, iterations=iterations,
            seed=args.seed, threads=args.threads, codebook_size=args.codebook,
            membership_error=args.membership_error, world_velocity_weight=args.world_velocity_weight,
            planted_foot_weight=args.planted_foot_weight, decompressor_skate_weight=args.decompressor_skate_weight,
            stepper_pose_weight=args.stepper_pose_weight, stepper_window=args.stepper_window,
            stepper_window_from=args.stepper_window_from, stepper_skate_weight=args.stepper_skate_weight,
            stepper_noise=args.stepper_noise, stepper_clip=args.stepper_clip,
            stepper_free_frames=args.stepper_free_frames, membership_probes=args.membership_probes,
            jump_landing=args.jump_landing)
    except SettingsError as error:
        flag = FLAGS.get(error.field)
        if flag is None:
            raise
        said = error.message.split(": ", 1)[1].replace("stepper_window (", "--stepper-window (")
        default = getattr(_RECIPE, error.field)
        shown = f"{default:g}" if isinstance(default, (int, float)) else str(default)
        note = LEARN[error.field].note
        raise StatematchError(f"{flag}: {said}", hint=f"{note}; e.g. {flag} {shown} (the default)") from None


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("learn", help="train learned motion matching (needs the `learn` extra: torch)")
    parser.add_argument("database", help="database store (.npz) or manifest (.yaml) to learn from")
    parser.add_argument("-o", "--out", required=True, help="model file to write (.npz)")
    parser.add_argument("--budget-s", type=float, default=DEFAULT_BUDGET_S,
                        help=f"at most this many seconds of training per stage (default {DEFAULT_BUDGET_S:g}: a safety stop "
                             "behind the iteration caps; inf: none)")
    parser.add_argument("--iterations", action="append", default=None, metavar="N|STAGE=N",
                        help="iterations per stage: N for every stage, or STAGE=N for one; repeatable, one value "
                             "each, later ones win (default "
                             + " ".join(f"{k}={v}" for k, v in DEFAULT_ITERATIONS.items())
                             + "; caps that bind before the budget give bit-reproducible training with a seed)")
    parser.add_argument("--stages", nargs="+", default=list(_STAGES), metavar="STAGE",
                        help="stages to train (default all: decompressor stepper projector); others from --init")
    parser.add_argument("--init", default=None, help="model to take the stages not trained from")
    parser.add_argument("--graph", action="append", default=[],
                        help="gameplay graph whose states' tag queries the projector learns (repeatable)")
    parser.add_argument("--subsets", nargs="+", default=[], metavar="QUERY",
                        help="more tag queries the projector learns (every frame is always one)")
    parser.add_argument("--latent", type=int, default=_RECIPE.latent_size, help="latent size per frame (default %(default)s)")
    parser.add_argument("--width", type=int, default=_RECIPE.compressor_width, help="hidden width of every network (default %(default)s)")
    parser.add_argument("--projector-width", type=int, default=None,
                        help="hidden width of the projector alone (default: --width); it runs at every search")
    parser.add_argument("--projector-layers", type=int, default=_RECIPE.projector_layers,
                        help="hidden layers of the projector (default %(default)s)")
    parser.add_argument("--codebook", type=int, default=_RECIPE.codebook_size,
                        help="frames per tag subset the learned runtime snaps jumps onto (default %(default)s; 0: none, and no "
                             "membership set)")
    parser.add_argument("--jump-landing", default=_RECIPE.jump_landing,
                        help="what the learned runtime's jumps land on: codebook (the subset codebook's state nearest "
                             "the projector's answer) or projector (its own answer, wherever its rollout stays in the "
                             "subset as long as a codebook state must; else the codebook) (default %(default)s)")
    parser.add_argument("--membership-error", type=float, default=_RECIPE.membership_error,
                        help="share of its checked points (every frame and each probe state) the membership set "
                             "(which keeps rollouts inside the active tag subset) may misplace (default %(default)s; "
                             "0: no set)")
    parser.add_argument("--world-velocity-weight", type=float, default=_RECIPE.world_velocity_weight,
                        help="decompressor loss weight on the joints' world-space velocities, root motion composed "
                             "in, the feet counted twice (default %(default)s; what keeps planted feet still on turns)")
    parser.add_argument("--planted-foot-weight", type=float, default=_RECIPE.planted_foot_weight,
                        help="decompressor loss weight on the feet's world-space velocity over the frame pairs the "
                             "database has their leg planted in (default %(default)s; 0: off, the loss of earlier versions)")
    parser.add_argument("--decompressor-skate-weight", type=float, default=_RECIPE.decompressor_skate_weight,
                        help="decompressor loss weight on its decoded frame pairs' own skate: each foot joint's "
                             "horizontal world speed, height-weighted near the ground as the output-only skate "
                             "(default %(default)s; 0: off)")
    parser.add_argument("--membership-probes", type=int, default=_RECIPE.membership_probes,
                        help="stepper rollouts (24 states each) from random frames, beside those from every codebook "
                             "frame, that the membership set must also place as the database does (default %(default)s; "
                             "0: the database's frames only)")
    parser.add_argument("--stepper-pose-weight", type=float, default=_RECIPE.stepper_pose_weight,
                        help="stepper loss weight on its states' decompressed poses (pose vector and the feet's "
                             "world-space velocity; default %(default)s; 0: states only, the loss of earlier versions)")
    parser.add_argument("--stepper-skate-weight", type=float, default=_RECIPE.stepper_skate_weight,
                        help="stepper loss weight on its decoded rollouts' own skate: each foot joint's horizontal "
                             "world speed, height-weighted near the ground as the output-only skate (default %(default)s; 0: off)")
    parser.add_argument("--stepper-free-frames", type=int, default=_RECIPE.stepper_free_frames,
                        help="frames the rollouts judged by --stepper-skate-weight run on past --stepper-window, with "
                             "no true frame to compare (default %(default)s)")
    parser.add_argument("--stepper-noise", type=float, default=_RECIPE.stepper_noise,
                        help="std of the noise added to each training rollout's first state, in the stepper's "
                             "normalised units (default %(default)s; 0: rollouts start on the data)")
    parser.add_argument("--stepper-clip", type=float, default=_RECIPE.stepper_clip,
                        help="clip the stepper's gradient norm to this (default %(default)s; 0: no clip)")
    parser.add_argument("--stepper-window", type=int, default=_RECIPE.stepper_window,
                        help="frames of each rollout the stepper is trained on (default %(default)s)")
    parser.add_argument("--stepper-window-from", type=int, default=_RECIPE.stepper_window_from,
                        help="a curriculum: the stepper's rollouts grow from this many frames to --stepper-window "
                             "over its stage (default %(default)s: no curriculum, every rollout --stepper-window long)")
    parser.add_argument("--seed", type=int, default=_RECIPE.seed, help="random seed (default %(default)s)")
    parser.add_argument("--threads", type=int, default=_RECIPE.threads, help="torch CPU threads (default %(default)s)")
    parser.add_argument("--json", default=None, help="write memory figures and training time to this JSON file")
    from engine.cli.progress import add_progress_flags

    add_progress_flags(parser)
    parser.set_defaults(func=run)


def graph_queries(path: str, db) -> list[str]:
    """The tag queries a graph's states search under (their `match:`, every `{enum}` value filled in)."""
    import itertools

    from engine.graph.compile import compile_report, graph_error
    from engine.graph.machine import fill_match
    from engine.graph.validate import validate_graph

    report = validate_graph(path, database=db)
    if not report.ok or report.graph is None:
        raise graph_error(report)
    graph = compile_report(report)
    queries = []
    for state in graph.states:
        if state.match is None:
            continue
        choices = [graph.variables[e].values for e in state.match_enums]
        queries.extend(fill_match(state, values) for values in itertools.product(*choices))
    return queries


def run(args: argparse.Namespace) -> int:
    from engine.cli.cmd_run import load_database
    from engine.database.tagquery import normalise_query

    out = Path(args.out)
    if out.suffix.lower() != ".npz":
        raise StatematchError(f"the model file must end in .npz, got {out}", hint="e.g. -o model.npz")
    if not out.parent.is_dir():
        raise StatematchError(f"no folder {out.parent} to write {out.name} into", hint="create it first")
    if not args.budget_s > 0:  # inf: no time stop, the caps alone
        raise StatematchError(f"--budget-s: expected a number > 0 (inf allowed), got {args.budget_s:g}",
                              hint=f"seconds of training per stage; e.g. --budget-s {DEFAULT_BUDGET_S:g} (the default)")
    iterations = parse_iterations(args.iterations)
    settings = learn_settings(args, iterations)  # every flag's range, before the database is loaded
    bad = [s for s in args.stages if s not in _STAGES]
    if bad:
        raise StatematchError(f"unknown stage {bad[0]!r}", hint=f"stages are: {', '.join(_STAGES)}")
    from engine.learned.train import import_torch, train_model

    import_torch()  # a clear error before any work when the extra is missing
    db = load_database(args.database)
    if db.num_frames < 2:
        raise StatematchError(f"{args.database} has {db.num_frames} frame(s); learning needs a database of clips")
    init = None
    if args.init:
        from engine.learned.model import check_database, load_model

        init = load_model(args.init)
        check_database(init, db, where=str(args.init))
    queries = [""]
    for text in [q for g in args.graph for q in graph_queries(g, db)] + list(args.subsets):
        db.frame_mask(text)  # unknown tags / syntax errors: TagQueryError with a did-you-mean
        key = normalise_query(text)
        if key not in queries:
            queries.append(key)
    from engine.runtime.player import playback_data

    settings = replace(settings, subsets=tuple(queries))
    print(f"learn: {db.num_frames} frames, {db.num_features} features, {db.skeleton.num_joints} joints; "
          f"latent {args.latent}, width {args.width}, {len(queries)} subset(s); stages {' '.join(args.stages)}, "
          f"at most {args.budget_s:g} s each; iterations "
          + " ".join(f"{k} {v}" for k, v in iterations.items() if k in args.stages))
    started = time.perf_counter()
    from engine.cli.progress import progress_bar, training_log  # a bar over the stages' caps (--quiet: none)

    with progress_bar(args, unit="it") as bar:
        model, reports, latents = train_model(db, playback_data(db), settings, stages=tuple(args.stages), init=init,
                                              log=training_log(bar, args.stages, args.budget_s, quiet=args.quiet,
                                                               caps=iterations))
    train_s = time.perf_counter() - started
    model.save(out)
    from engine.learned.memory import memory_table

    table = memory_table(db, model, latents)
    totals = {mode: parts["total"] for mode, parts in table.items()}
    print(f"wrote {out}: lookup {totals['lookup'] / 1e6:.2f} MB, decompressor only "
          f"{totals['decompressor'] / 1e6:.2f} MB, learned {totals['learned'] / 1e6:.2f} MB "
          f"({totals['lookup'] / totals['learned']:.1f}x smaller); trained in {train_s:.1f} s")
    if args.json:
        report = {"bytes": totals, "components": table, "train_s": round(train_s, 2),
                  "ratio": {"decompressor": totals["lookup"] / totals["decompressor"],
                            "learned": totals["lookup"] / totals["learned"]},
                  "stages": {r.name: {"iterations": r.iterations, "seconds": round(r.seconds, 2), "loss": r.loss,
                                      "curve": r.curve} for r in reports},
                  "frames": db.num_frames, "subsets": list(queries)}
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0
