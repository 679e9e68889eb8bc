"""Learned motion matching inside the character's own frame loop.

`Character(db_or_model, learned=model)` hands its search to `LearnedSource.search`. The character keeps
playing a *database* as always — intent, trajectory, search timing, inertialization, time warping, root
motion, sync, foot locks and montages are untouched — but the database it plays is a short buffer this
source generates: at every search the stepper rolls out the current (features, latent) state as far as
the character can play before the next search and CONTINUE_INTERVALS more (range 0, the continuation; a
search that plays on while the buffer still reaches the next search leaves it as it is) and, when the projector's answer for the query (in the
active state's subset, snapped onto the model's subset codebook: a real frame of that subset, one whose rollout stays in it
until the next search, `_jump_book`) costs
less than continuing, rolls that out too, as far as the next search (range 1, the jump target); anchored (`model.anchored()`), playing
on restarts from the subset's codebook frame nearest to the shown state at every search; a search
`CharacterSettings.learned_play_on_limit_s` after the last jump jumps to the projector's answer (the stepper
drifts). Under a tag query each rollout ends where its states leave the subset (two in a row whose nearest database frame,
as the model's membership set tells it, lies outside), so the character searches there and jumps back
in, as lookup does where a subset's run ends. The
decompressor turns every buffered state into a pose, root motion and contacts, row by row (a state's pose
is the same bits however many states are decoded with it). No animation database
and no torch are needed; with a database given, each output frame also reports the database frame
nearest to its features (`db_frame`, range and time), which is how tag compliance is measured; it is made
when the frame's output first reads it (`report_later`, engine.runtime.character.ReportedOnRead).

`DecompressorSource` is the middle mode of the seed talk's table (`Character(db, learned=
DecompressorOnly(model))`): the database's features, tags and rule masks stay and the lookup search runs
on them as always, but no pose is stored: a search decompresses the frames it will play (the answer's
frames up to the next search, the shown frame's, CONTINUE_INTERVALS more, when it plays on; from the stored
features and the model's per-frame latents) into the same kind of buffer, and keeps the buffer when it
plays on while that still reaches the next search. Playing on never leaves the active subset: a buffer ends at the subset run's last frame.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, fields
from typing import Any, Callable

import numpy as np
import numpy.typing as npt

from engine.database.model import MotionDatabase
from engine.database.store import layout_from_json
from engine.learned.inference import decode_each, decode_rows, poses_from_rows, resume, rollout, subset_index
from engine.learned.kernels import (buffer_arrays, cell_radii, first_outside_run, leg_chains, leg_heights,
                                    project_row)
from engine.learned.membership import RUNTIME_PROBE
from engine.learned.model import JUMP_LANDINGS, LearnedModel, ModelError, check_database
from engine.learned.nearest import cached_nearest_index
from engine.motion.skeleton import Skeleton
from engine.runtime.player import PLAYBACK_CACHE_KEY, PlaybackData
from engine.search.request import SearchRequest, _normalise_history
from engine.search.result import CONTINUE, JUMP, SearchResult, make_result
from engine.search.settings import forced_search_settings

F32 = npt.NDArray[np.float32]
# Consecutive states outside the subset that cut a rollout, for a model whose header does not say
# (`membership_run`): a set grown on the database's frames alone misplaces some stepped states, so a
# state flickering out alone is not trusted; a set grown on stepper rollouts too is (its header says 1).
MEMBER_RUN = 2
# A search steps (and decodes) only the states the character can reach before the next regular search
# (search_interval + this margin, for time warping's faster rates and a longer frame); playing on extends
# the buffer by CONTINUE_INTERVALS more, so the searches after keep it. A player that still gets to the end
# of a range the stepper could go on with (a search skipped, a long frame) has it extended there.
REACH_MARGIN_S = 0.05
CONTINUE_INTERVALS = 2  # search intervals of states a search that plays on steps past the next search
_RANGE_NAMES: dict[int, tuple[str, ...]] = {}
_NEW = object.__new__
_RESULT_FIELDS = tuple(f.name for f in fields(SearchResult))


# Each model's jump books (`LearnedSource._jump_book`), shared by all its characters; weak, so a model no
# longer used takes its books with it.
_JUMP_BOOKS: "weakref.WeakKeyDictionary[Any, dict[tuple[int, int], Any]]" = weakref.WeakKeyDictionary()


def _replaced(result: SearchResult, **changes: Any) -> SearchResult:
    """`dataclasses.replace(result, **changes)` without the constructor's per-field cost (`make_result`)."""
    values = {name: getattr(result, name) for name in _RESULT_FIELDS}  # (getattr: a pending batch result fills)
    values.update(changes)
    return make_result(**values)


def buffer_playback(rot: F32, pos: F32, rates: F32, velocities: F32, root_pos: Any, root_yaw: Any,
                    ranges: Any, bounds: list[tuple[int, int]], fps: float, roots: Any) -> PlaybackData:
    """The `PlaybackData` of a buffer (`bounds`: its ranges as (start, stop) pairs, the same as `ranges`).
    Built by the constructor: a hand-filled copy of its derived attributes saved nothing measurable per swap."""
    return PlaybackData(rotations=rot, positions=pos, angular_velocities=rates, velocities=velocities,
                        root_positions=root_pos, root_yaw=root_yaw, ranges=ranges, fps=fps, roots=roots)


def _range_names(count: int) -> tuple[str, ...]:
    """The names of a buffer's ranges (`learned_0`, ...), made once per count."""
    names = _RANGE_NAMES.get(count)
    if names is None:
        names = _RANGE_NAMES[count] = tuple(f"learned_{i}" for i in range(count))
    return names


@dataclass(frozen=True, eq=False)
class SourceTables:
    """The arrays a learned source derives from its model (and database) when it is made and never writes,
    by attribute name (its dicts: caches filled on first use, the same values in any copy). A copy or
    pickle of a character keeps one of them for the original and its copies (engine.runtime.copying.SHARED):
    the source's `__getstate__` leaves the attributes out and its `__setstate__` sets them again from here."""

    values: dict[str, Any]


class _SharedTables:
    """A source whose model-derived attributes named in `_TABLES` are kept in its `SourceTables`."""

    _TABLES: tuple[str, ...] = ()

    def _keep_tables(self) -> None:
        self._tables = SourceTables({name: self.__dict__[name] for name in self._TABLES})

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        for name in self._TABLES:
            state.pop(name, None)
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self.__dict__.update(self._tables.values)



def snap_index(book_x: Any, book_norms: Any, xp: F32) -> int:
    """The jump book entry a jump snaps onto: the nearest to the projector's answer `xp` in feature space
    (the argmin of |b|^2 - 2 b.xp, the squared distance less |xp|^2); `benchmarks/learned_quality.py` reads it too."""
    return int(np.argmin(book_norms - 2.0 * (book_x @ xp)))

class LearnedSource(_SharedTables):
    """Generates the buffer the character plays, from the learned model (see the module docstring).

    model: the LearnedModel; db: the database it was trained on (optional: only for reporting the
    nearest database frame of each output frame); horizon_s: seconds the buffer the character starts on
    covers (later ones reach the next search: `reach`).

    Its buffer database (`db`, with its playback and kernel data) is a `MotionDatabase`, which a character's
    copies share (engine.runtime.copying.SHARED): a buffer is only ever replaced by a new one (`_buffer`,
    `_install`), never written in place, so a copy swapping its buffer leaves the original's alone. Keep it so.
    """

    _TABLES = ("_book", "_members", "_member_bounds", "_slot_books", "_jump_books")

    def __init__(self, model: LearnedModel, db: MotionDatabase | None = None, horizon_s: float = 0.2) -> None:
        self.model = model
        self._jumped_at = 0.0  # the character's clock at the last jump (learned_play_on_limit_s counts from there)
        header = model.header
        if db is not None:
            check_database(model, db)
            self.skeleton = db.skeleton
        else:
            sk = header["skeleton"]
            self.skeleton = Skeleton(tuple(sk["names"]), np.asarray(sk["parents"]),
                                     np.zeros((len(sk["names"]), 3)),
                                     end_sites={int(k): tuple(v) for k, v in sk["end_sites"].items()})
        self.report_db = db
        self.fps = float(header["fps"])
        self.frames = max(4, int(math.ceil(horizon_s * self.fps)) + 2)
        self._open: set[int] = set()  # the buffer's ranges that end only because no more was stepped
        self.layout = layout_from_json(header["feature_layout"])
        self.mean = np.asarray(header["feature_mean"], dtype=np.float32)
        self.scale = np.asarray(header["feature_scale"], dtype=np.float32)
        self.roots = np.asarray(self.skeleton.parents) < 0
        self._header = {"roles": header.get("roles"), "schema_hash": header.get("schema_hash", "")}
        self._subset: dict[Any, int] = {}
        self._tags: Any = None
        self._started = False
        self.anchored = bool(model.header.get("anchored", False))
        # The subset codebook (when the model has one) keeps jumps in the active subset: the projector's
        # answer snaps onto the subset's nearest codebook state, a real frame of it (with no tag query,
        # of the whole codebook: a real pose skates less than the projector's in-between answer). Where a
        # rollout leaves the subset is the membership set's call (below), not the codebook's: cutting
        # where the nearest codebook frame left it gave no better compliance, more jumps and skate.
        book = model.arrays.get("codebook_states")
        self._book = None
        self._stayed = None  # this search's `_stays` rollout: (answer, xs, zs, states), for `_jump_rollout`
        # header "jump_landing" = "projector": a jump keeps the projector's own answer where its rollout stays in
        # the subset as long as a snapped one must (_stays), else snaps as above (docs/learned.md, tenth pass)
        self._land_projected = model.header.get("jump_landing", JUMP_LANDINGS[0]) == JUMP_LANDINGS[1]
        if book is not None and len(book):
            d = model.num_features
            bx = book[:, :d] * model.arrays["x_scale"]
            bz = book[:, d:] * model.arrays["z_scale"] + model.arrays["z_mean"]
            members = model.arrays["codebook_members"] > 0.5
            bx = bx.astype(np.float32)  # float32 (as the projector answers): the snap's product costs ~2/3
            self._book = (bx, bz.astype(np.float32), members, (bx.astype(np.float64) ** 2).sum(1).astype(np.float32))
        # The membership set (engine.learned.membership): a rollout is cut where its state's nearest
        # database frame (as the set tells it) leaves the active subset, so the character searches and
        # jumps back in, as lookup does where a subset's run ends.
        self._members = self._member_bounds = None
        self._member_run = max(1, int(model.header.get("membership_run", MEMBER_RUN)))
        if "membership_features" in model.arrays:
            a = model.arrays
            d = a["membership_features"].shape[1]
            codes, starts = a["membership_features"], a["membership_cell_starts"].astype(np.int64)
            centroids = a["membership_centroids"]
            scale = a.get("membership_scale", np.ones(d, dtype=np.float32))
            offset = a.get("membership_offset", np.zeros(d, dtype=np.float32))
            # (codes, labels, centroids, starts) and (scale, offset, the cells' radii): first_outside_run's
            self._members = (codes, a["membership_labels"].astype(np.int64), centroids, starts)
            self._member_bounds = (scale, offset, cell_radii(codes, starts, centroids, scale, offset))
        self._slot_books: dict[int, Any] = {}
        # Shared by every source of this model (model-derived, 30-80 ms a subset to make: `prepare_jumps`
        # makes them at Engine.load, so no character's first jump into a state pays it).
        self._jump_books: dict[tuple[int, int], Any] = _JUMP_BOOKS.setdefault(model, {})
        self._keep_tables()
        self._chains: dict[Any, Any] = {}
        self._rows: dict[int, F32] = {}
        if db is not None:  # report()'s exact nearest-frame index (made once per database)
            self._nearest = cached_nearest_index(db)
            self._last_nearest = -1  # the last report's frame: the next one's likely neighbour
        d = model.num_features
        start = model.arrays["start"]
        xs, zs, states = rollout(model, start[:d], start[d:], self.frames, states=True)
        self.db = self._buffer([(xs, zs)], states)
        self._open = {0}

    def _buffer(self, parts: list[tuple[Any, ...]], states: F32 | None = None,
                carried: tuple[int, int] | None = None) -> MotionDatabase:
        """A small database of the rolled-out states (one range per part) with its playback arrays.

        A part is (xs, zs) or (xs, zs, ys): ys, the pose vectors of its first len(ys) states, already
        decoded (the buffer's own, kept from an earlier search); the rest are decoded here, row by row.
        states: the stepper's normalised states of the buffer's frames (a continuation resumes from them).
        carried (start, stop): the first part's states up to the current buffer's frame `stop` are its frames
        from `start` on, so report()'s answers for them carry over (the same states: the same nearest frame)."""
        self.s = states
        before = getattr(self, "_reported", None)
        x = np.concatenate([p[0] for p in parts])
        z = np.concatenate([p[1] for p in parts])
        known = [p[2] if len(p) > 2 else None for p in parts]
        todo = [(i, 0 if k is None else len(k)) for i, k in enumerate(known)]
        todo = [(i, a) for i, a in todo if a < len(parts[i][0])]
        if todo:
            fresh = decode_each(self.model, np.concatenate([parts[i][0][a:] for i, a in todo]),
                                np.concatenate([parts[i][1][a:] for i, a in todo]))
            at = 0
            for i, a in todo:
                n = len(parts[i][0]) - a
                known[i] = fresh[at:at + n] if a == 0 else np.concatenate([known[i], fresh[at:at + n]])
                at += n
        y = known[0] if len(known) == 1 else np.concatenate(known)
        self.x, self.z, self.y = x, z, y
        self._reported: dict[int, tuple[int, int, float]] = {}  # report()'s answers for this buffer's frames
        if carried is not None and before and self.report_db is not None:  # (without one: buffer frames)
            start, stop = carried
            stop = min(stop, start + len(parts[0][0]))
            self._reported = {f - start: found for f, found in before.items() if start <= f < stop}
        n = len(x)
        bounds, at = [], 0
        for p in parts:
            bounds.append((at, at + len(p[0])))
            at += len(p[0])
        self._bounds = bounds
        ranges = np.array(bounds, dtype=np.int64)
        # The poses, the predicted root motion integrated within each range and the joints' rates, in
        # float32 for the player (one compiled call: kernels.buffer_arrays).
        rot, pos, rates, velocities, root_pos, root_yaw, root_rot, contacts = buffer_arrays(
            np.ascontiguousarray(y), len(self.roots), ranges, self.fps)
        playback = buffer_playback(rot, pos, rates, velocities, root_pos, root_yaw, ranges, bounds, self.fps,
                                   self.roots)
        blank = self._blank(n)
        # MotionDatabase(...) with every field, its instance dict filled at once (this runs at every swap; the
        # frozen dataclass's __init__ sets each of its 22 fields through object.__setattr__): the same record,
        # with its range_of_frame made from the bounds.
        db = _NEW(MotionDatabase)
        db.__dict__.update({
            "skeleton": self.skeleton, "fps": self.fps, "local_rotations": rot, "local_positions": pos,
            "root_positions": root_pos.astype(np.float32), "root_rotations": root_rot,
            "root_velocities": blank["zeros3"], "root_angular_velocities": blank["zeros"], "contacts": contacts,
            "features": x, "feature_mean": self.mean, "feature_scale": self.scale, "feature_layout": self.layout,
            "ranges": ranges, "range_names": _range_names(len(ranges)), "tag_names": (),
            "tag_bits": blank["tag_bits"], "excluded": blank["false"], "block_transition_in": blank["false"],
            "cost_bias": blank["zeros"], "header": self._header,
            "_cache": {"range_of_frame": np.repeat(np.arange(len(bounds), dtype=np.int32),
                                                   [b - a for a, b in bounds])}})
        db._cache[PLAYBACK_CACHE_KEY] = playback
        return db

    def _blank(self, n: int) -> dict[str, np.ndarray]:
        """The zero columns of an n-frame buffer (no tags, rules, bias or stored root velocity), made once per
        length and shared by the buffers of that length (read-only)."""
        blanks = self.__dict__.setdefault("_blanks", {})
        found = blanks.get(n)
        if found is None:
            found = blanks[n] = {"zeros3": np.zeros((n, 3), dtype=np.float32), "zeros": np.zeros(n, dtype=np.float32),
                                 "tag_bits": np.zeros(n, dtype=np.uint64), "false": np.zeros(n, dtype=bool)}
            for array in found.values():
                array.setflags(write=False)
        return found

    def _install(self, character: Any, db: MotionDatabase) -> None:
        """Hand the character a new buffer to play (with its swing lift's foot-height table)."""
        character.db = self.db = db
        character.data = db._cache[PLAYBACK_CACHE_KEY]
        lift = character._lift
        if lift is not None:
            lift.table = self.foot_heights(lift.legs)

    def foot_heights(self, legs: tuple[Any, ...]) -> npt.NDArray[np.float64]:
        """(N, K, 2) the buffer's ankle and toe heights per leg (`footlift.foot_height_table`, compiled)."""
        chains = self._chains.get(legs)
        if chains is None:
            chains = self._chains[legs] = leg_chains(self.skeleton.parents, legs)
        data = self.db._cache[PLAYBACK_CACHE_KEY]
        return leg_heights(data.rotations, data.positions, *chains)

    def planted_heights(self, legs: tuple[Any, ...]) -> npt.NDArray[np.float64] | None:
        """Per leg, its ankle's planted height (`footlock.planted_heights`: the median over contact frames)
        over the subset codebook's frames, the decompressor's contacts and the frames' own features (the
        buffer the character starts on is too short to tell); the database's when there is no codebook."""
        from types import SimpleNamespace

        from engine.runtime.footlock import planted_heights

        if self._book is None:
            return None if self.report_db is None else planted_heights(self.report_db, legs)
        bx, bz = self._book[0], self._book[1]
        contacts = poses_from_rows(self.model, decode_rows(self.model, bx, bz)).contacts
        frames = SimpleNamespace(skeleton=self.skeleton, feature_layout=self.layout, contacts=contacts,
                                 features=bx, feature_scale=self.scale, feature_mean=self.mean)
        return planted_heights(frames, legs)

    def reach(self, character: Any) -> tuple[int, int]:
        """The states from the shown one on that a search needs: those the character can reach before the
        next regular search (search_interval + REACH_MARGIN_S, and a frame to blend towards), and those
        a search that plays on generates (CONTINUE_INTERVALS search intervals more, so the next searches keep them)."""
        interval = float(character.settings.search_interval)
        reach = int(math.ceil((interval + REACH_MARGIN_S) * self.fps)) + 2
        return reach, reach + int(math.ceil(CONTINUE_INTERVALS * interval * self.fps))

    def _shown(self, character: Any) -> tuple[int, float]:
        """The buffer frame the character shows now and the time it is past that frame."""
        data = character.data
        r = character.range_index
        start, stop = data._starts[r], data._stops[r]
        i = min(int(math.floor(character.time * self.fps + 1e-9)), stop - start - 1)
        return start + i, max(character.time - i / self.fps, 0.0)

    def search(self, character: Any, request: SearchRequest) -> SearchResult:
        """Project the query (in the request's subset), compare with continuing, and regenerate the
        buffer: the character plays on from range 0 at the same pose, or jumps to range 1."""
        shown, frac = self._shown(character)
        x_cur, z_cur = self.x[shown], self.z[shown]
        reach, more = self.reach(character)
        r_shown = int(self.db.range_of_frame[shown])
        stop = int(self.db.ranges[r_shown][1])
        # At the end of a range the stepper could have gone on with (not cut where it left the subset), the
        # character had played on: this search plays on too unless the projector's answer is better.
        extended = (request.current_frame is None and self._started and request.tags == self._tags
                    and r_shown in self._open and shown >= stop - 2)
        key = request.tags
        slot = self._subset.get(key)
        if slot is None:
            slot = self._subset[key] = subset_index(self.model, key)
        q = np.asarray(request.query, dtype=np.float32)
        self._stayed = None  # (this search's _stays rollout, if it makes one)
        xp, zp = self._project(q, slot)
        if self._book is not None and not (self._land_projected and self._stays(xp, zp, slot, request.settings, character)):
            # onto the subset's nearest codebook state that stays in it (_jump_book)
            sx, sz, snorms = self._jump_book(slot, self._stay_frames(request.settings, character))
            snap = snap_index(sx, snorms, xp)
            xp, zp = sx[snap].astype(np.float32), sz[snap]
        projected = float(((xp - q) ** 2).sum())
        settings = request.settings
        continuing = float(((x_cur - q) ** 2).sum()) + float(settings.continuing_pose_bias)
        clock = float(character.clock)
        limit = float(character.settings.learned_play_on_limit_s)
        jump = (not self._started or key != self._tags or (request.current_frame is None and not extended)
                or projected < continuing - float(settings.selection_threshold)
                or (limit > 0.0 and clock - self._jumped_at >= limit - 1e-9))
        self._started, self._tags = True, key
        if not jump and self.anchored and self._book is not None:
            # Anchored: playing on restarts from the subset's codebook state nearest to the shown state (a
            # small, inertialized jump), so the stepper never runs longer than one search interval.
            sx, sz, _, states = self._slot_book(slot)
            arrays = self.model.arrays
            cur = np.concatenate([x_cur / arrays["x_scale"], (z_cur - arrays["z_mean"]) / arrays["z_scale"]])
            a = int(np.argmin(((states - cur) ** 2).sum(1)))
            xp, zp, jump = sx[a].astype(np.float32), sz[a], True
        if jump:
            self._jumped_at = clock
        if not jump:
            # Playing on: while the buffer holds the states the character can reach before the next search,
            # it stays as it is (the stepper's states do not depend on when they are stepped); else it is
            # extended by CONTINUE_INTERVALS more.
            if stop - shown >= reach and not extended:
                return make_result(
                    frame=shown, status=CONTINUE, kept_current=True, cost=continuing, channel_costs={}, bias={},
                    continuing_cost=continuing, considered=1, candidates=1, evaluated=1, discarded={},
                    range_index=int(character.range_index), time=float(character.time), backend="learned")
        # Range 0 plays on from the shown frame: the buffer's own states from there on, extended by the
        # stepper (a jump only needs its first two frames, for the inertialization); range 1 is the jump's.
        first, states = self._continuation(shown, 2 if jump else more, slot)
        parts = [first]
        open_ = set() if jump else ({0} if len(first[0]) == more else set())
        if jump:
            xs, zs, held = self._jump_rollout(xp, zp, reach)
            n = self._inside(xs, slot)
            parts.append((xs[:n], zs[:n]))
            states = np.concatenate([states, held[:n]])
            if n == reach:
                open_ = {1}
        self._open = open_
        self._install(character, self._buffer(parts, states, (shown, stop)))
        character.range_index, character.time = 0, frac
        frame = len(parts[0][0]) if jump else 0  # range 1 starts where range 0 ends
        return make_result(
            frame=frame, status=JUMP if jump else CONTINUE, kept_current=not jump,
            cost=projected if jump else continuing, channel_costs={}, bias={}, continuing_cost=continuing,
            considered=1, candidates=1, evaluated=1, discarded={}, range_index=1 if jump else 0,
            time=0.0 if jump else frac, backend="learned")

    def _project(self, q: F32, slot: int) -> tuple[F32, F32]:
        """`inference.project` with the projector's input row kept per subset (its one-hot slot set)."""
        row = self._rows.get(slot)
        if row is None:
            row = self._rows[slot] = np.zeros((1, self.model.num_features + len(self.model.subsets)), np.float32)
            row[0, self.model.num_features + slot] = 1.0
        arrays = self.model.arrays
        flat, meta = self.model.projector.packed  # (the Mlp's own one-row path, without its checks)
        return project_row(q, row, flat, meta, arrays["x_scale"], arrays["z_scale"], arrays["z_mean"])

    def _slot_book(self, slot: int) -> tuple[Any, F32, Any, F32]:
        """The codebook entries of one subset: features, latents, squared feature norms and
        normalised states (cached per subset)."""
        book = self._slot_books.get(slot)
        if book is None:
            bx, bz, members, norms = self._book
            inside = members[:, slot]
            book = self._slot_books[slot] = (bx[inside], bz[inside], norms[inside],
                                             self.model.arrays["codebook_states"][inside])
        return book

    def _stays(self, xp: F32, zp: F32, slot: int, settings: Any, character: Any) -> bool:
        """Whether the projector's own answer may be a jump's landing: its rollout stays in the subset (as
        `_inside` cuts it) for the frames `_jump_book` asks of a codebook state."""
        if self._members is None or not self.model.subsets[slot]:
            return True
        frames = self._stay_frames(settings, character)
        xs, zs, held = rollout(self.model, xp, zp, frames, states=True)
        self._stayed = (xp, xs, zs, held)  # (a jump from this very answer goes on from it: _jump_rollout)
        return self._inside(np.ascontiguousarray(xs, dtype=np.float32), slot, keep=1) >= frames

    def _jump_rollout(self, xp: F32, zp: F32, reach: int) -> tuple[F32, F32, F32]:
        """`rollout(model, xp, zp, reach, states=True)`: where this search's `_stays` already rolled out the
        first frames from this very answer (a landing kept on the projector's), those go on by `resume`,
        which steps exactly as the one rollout would (the same bits), so they are not stepped twice."""
        stayed, self._stayed = self._stayed, None
        if stayed is None or stayed[0] is not xp or len(stayed[1]) > reach:
            return rollout(self.model, xp, zp, reach, states=True)
        _, xs, zs, held = stayed
        more_x, more_z, more_held = resume(self.model, held[-1], reach - len(xs) + 1)
        return (np.concatenate([xs, more_x[1:]]), np.concatenate([zs, more_z[1:]]),
                np.concatenate([held, more_held[1:]]))

    def _stay_frames(self, settings: Any, character: Any) -> int:
        """How many frames a jump target's rollout must stay in the subset: the search's range-end margin
        (`range_end_margin_s`, lookup's rule that a candidate has that long left to play in its range), at
        most the frames the character plays until the next regular search (search_interval +
        REACH_MARGIN_S: it searches there anyway), at least the two frames a range needs."""
        margin = int(math.ceil(float(settings.range_end_margin_s) * self.fps - 1e-9))
        until = int(math.ceil((float(character.settings.search_interval) + REACH_MARGIN_S) * self.fps - 1e-9))
        return max(2, min(until, margin))

    def prepare_jumps(self, character: Any, policies: Any) -> None:
        """Make the jump books (`_jump_book`) every policy's subset can need, for this character's settings:
        `prepare_engine` calls it at load, so a first jump into a state is not a 30-80 ms hitch."""
        if getattr(self, "_book", None) is None:  # (no codebook, or the decompressor-only source: no snap)
            return
        for policy in policies:
            if policy.tags is None or type(policy.tags) is not str:
                continue
            slot = self._subset.get(policy.tags)
            if slot is None:
                slot = self._subset[policy.tags] = subset_index(self.model, policy.tags)
            for settings in (policy.settings, forced_search_settings(policy.settings)):
                self._jump_book(slot, self._stay_frames(settings, character))

    def _jump_book(self, slot: int, frames: int) -> tuple[F32, F32, F32]:
        """The subset codebook entries (features, latents, squared feature norms) a jump may snap onto: those
        whose stepper rollout stays in the subset (by the membership set, as `_inside` cuts it) for `frames`
        frames, as lookup takes no candidate within `range_end_margin_s` of its range's end; where none does,
        those that stay longest. Without it a jump onto a state that leaves the subset at once plays a frame
        or two, ends its range and jumps again (on Bandai's dash most codebook states leave within 2-6
        frames: the graph's sprint jumped every frame). Cached per subset and length."""
        key = (slot, frames)
        found = self._jump_books.get(key)
        if found is None:
            sx, sz, snorms, _ = self._slot_book(slot)
            if self._members is None or not self.model.subsets[slot] or len(sx) == 0:
                found = sx, sz, snorms
            else:
                xs, _ = rollout(self.model, sx, sz, frames)  # (frames, B, D): every entry's rollout at once
                stays = np.array([self._inside(np.ascontiguousarray(xs[:, b]), slot, keep=1) for b in range(len(sx))])
                keep = stays >= min(frames, int(stays.max()))
                found = sx[keep], sz[keep], snorms[keep]
            self._jump_books[key] = found
        return found

    def _continuation(self, shown: int, frames: int, slot: int) -> tuple[tuple[F32, F32, Any], F32]:
        """`frames` states on from the shown buffer frame: those the buffer holds (rolled out, and
        checked, at an earlier search), then the stepper's next ones, resumed from the last one's normalised
        state, so they are those one longer rollout gives (cut where they leave the subset); with the pose
        vectors of those the buffer held (the new ones are decoded with the buffer), and the normalised states."""
        stop = int(self.db.ranges[int(self.db.range_of_frame[shown])][1])
        end = min(stop, shown + frames)
        xs, zs, ys, ss = self.x[shown:end], self.z[shown:end], self.y[shown:end], self.s[shown:end]
        need = frames - len(xs)
        if need <= 0:
            return (xs, zs, ys), ss
        ex, ez, es = resume(self.model, ss[-1], need + 1)
        n = self._inside(ex, slot, keep=1 if len(xs) > 1 else 2)  # a range needs two frames
        return (np.concatenate([xs, ex[1:n]]), np.concatenate([zs, ez[1:n]]), ys), np.concatenate([ss, es[1:n]])

    def _inside(self, xs: F32, slot: int, keep: int = 2) -> int:
        """How many of a rollout's frames (features xs) to keep: those before the first state (after the
        start) that begins `membership_run` (the model header's, else MEMBER_RUN) in a row whose nearest
        database frame, by the membership set, lies outside the active subset (at least `keep`); every
        frame without a tag query or a membership set."""
        if self._members is None or not self.model.subsets[slot] or len(xs) <= keep:
            return len(xs)
        # (compiled: the states looked up one by one, stopping at the run's end; only where the state stays
        # out: with membership_run > 1 a frame flickering out alone does not count)
        first = first_outside_run(np.ascontiguousarray(xs[1:], dtype=np.float32), *self._members, RUNTIME_PROBE,
                                  *self._member_bounds, 1 << slot, self._member_run)
        return max(keep, first + 1) if first >= 0 else len(xs)

    def report(self, frame: int) -> tuple[int, int, float]:
        """(db_frame, range, time) an output frame reports: the database frame nearest to the buffer
        frame's features when a database was given, else the buffer's own frame."""
        found = self._reported.get(frame)  # (kept per buffer: a buffer frame shows for a few updates)
        if found is not None:
            return found
        if self.report_db is not None:
            return self._nearest_report(self.x, self._reported, frame)
        r = 0
        while frame >= self._bounds[r][1]:
            r += 1
        found = self._reported[frame] = frame, r, (frame - self._bounds[r][0]) / self.fps
        return found

    def report_later(self, frame: int) -> tuple[int, int, float] | Callable[[], tuple[int, int, float]]:
        """`report(frame)` where it is known or cheap; else a function that makes it when called (the exact
        nearest-database-frame search), bound to this buffer's states, so a frame output nobody reads the
        report of does not pay for it (engine.runtime.character.ReportedOnRead)."""
        found = self._reported.get(frame)
        if found is not None or self.report_db is None:
            return self.report(frame)
        x, reported = self.x, self._reported  # (a buffer's arrays are never written after it is made)
        return lambda: self._nearest_report(x, reported, frame)

    def _nearest_report(self, x: npt.NDArray[np.float32], reported: dict, frame: int) -> tuple[int, int, float]:
        """(db_frame, range, time) of the database frame nearest to x[frame], kept in `reported` (its buffer's)."""
        found = reported.get(frame)
        if found is not None:
            return found
        db = self.report_db
        nearest = self._nearest.nearest(x[frame], self._last_nearest)
        if nearest < 0:  # (only a non-finite feature vector is nearer to no frame)
            raise ModelError(
                f"the learned model produced non-finite features at buffer frame {frame}, so no database frame "
                "is nearest to it", hint="the model's stepper diverged: retrain it (`statematch learn`)")
        self._last_nearest = nearest
        r = int(db.range_of_frame[nearest])
        found = reported[frame] = nearest, r, (nearest - int(db.ranges[r][0])) / db.fps
        return found


class DecompressorSource(LearnedSource):
    """Decompressor-only mode: lookup search over the database's features, poses from the decompressor.

    db: the database the model was trained on; only its features, tags, ranges and rule masks are read
    (a test runs it on a database whose pose arrays are NaN). The model must hold the latents of every
    frame (`statematch learn` saves them).
    """

    _TABLES = ("_features", "_latents", "_stops", "_run_ends")

    def __init__(self, model: LearnedModel, db: MotionDatabase, horizon_s: float = 0.2) -> None:
        from engine.learned.model import ModelError

        if db is None:
            raise ModelError("the decompressor-only mode needs the database (its features and tags)",
                             hint="pass the database: Character(db, learned=DecompressorOnly(model))")
        latents = model.arrays.get("latents")
        if latents is None or len(latents) != db.num_frames:
            raise ModelError("this learned model holds no latents for the database's frames",
                             hint="retrain it with this statematch's `statematch learn` (it saves them)")
        check_database(model, db)
        self.model, self.report_db = model, db
        self.skeleton = db.skeleton
        self.fps = float(db.fps)
        self.frames = max(4, int(math.ceil(horizon_s * self.fps)) + 2)
        self.layout, self.mean, self.scale = db.feature_layout, db.feature_mean, db.feature_scale
        self.roots = np.asarray(self.skeleton.parents) < 0
        self._header = {"roles": db.header.get("roles"), "schema_hash": db.header.get("schema_hash", "")}
        self._features = np.asarray(db.features, dtype=np.float32)
        self._latents = np.asarray(latents, dtype=np.float32)
        self._stops = np.asarray(db.ranges, dtype=np.int64)[db.range_of_frame, 1]  # each frame's range end
        self._run_ends: dict[Any, npt.NDArray[np.int64]] = {}
        self._keep_tables()
        self._history: list[tuple[int, float]] = []
        self._chains: dict[Any, Any] = {}
        self._clock = 0.0
        self._origin = np.zeros(0, dtype=np.int64)
        self._open: set[int] = set()
        self._window_tags: Any = None
        self.db = self._window([int(db.ranges[0][0])], None, [self.frames])

    def _window(self, firsts: list[int], tags: Any, lengths: list[int]) -> MotionDatabase:
        """The buffer of the frames from each of `firsts` on (one range each, `lengths` long at most, cut at
        the database range's end and at the end of the subset run that holds it)."""
        parts, origin = [], []
        ends = self._subset_run_ends(tags)
        # the pose vectors already decoded: the current buffer's, by database frame (reused as a prefix)
        held = {int(g): i for i, g in enumerate(self._origin)} if len(self._origin) else {}
        self._open, self._window_tags = set(), tags
        for r, (f, length) in enumerate(zip(firsts, lengths)):
            stop = min(f + length, int(self._stops[f]))
            if ends is not None and ends[f] >= 0:
                stop = min(stop, int(ends[f]) + 1)
            stop = max(stop, f + 2) if f + 2 <= int(self._stops[f]) else max(stop, f + 1)
            if stop == f + length:  # cut only by its length: the character may play on past its end
                self._open.add(r)
            at, n = held.get(f), 0
            while at is not None and f + n < stop and held.get(f + n) == at + n:
                n += 1
            known = self.y[at:at + n] if n else None
            parts.append((self._features[f:stop], self._latents[f:stop]) + ((known,) if n else ()))
            origin.append(np.arange(f, stop))
        self._origin = np.concatenate(origin)
        return self._buffer(parts)

    def planted_heights(self, legs: tuple[Any, ...]) -> npt.NDArray[np.float64] | None:
        """Per leg, its ankle's planted height from the database's features and contacts (as lookup)."""
        from engine.runtime.footlock import planted_heights

        return planted_heights(self.report_db, legs)

    def _subset_run_ends(self, tags: Any) -> npt.NDArray[np.int64] | None:
        if tags is None:
            return None
        ends = self._run_ends.get(tags)
        if ends is None:
            from engine.runtime.player import cached_subset_run_ends

            ends = self._run_ends[tags] = cached_subset_run_ends(self.report_db, tags)
        return ends

    def search(self, character: Any, request: SearchRequest) -> SearchResult:
        """The lookup search on the database (the played frame as its continuation), then the buffer of
        the frames to play next, decompressed."""
        from engine.search import search

        shown, frac = self._shown(character)
        now = int(self._origin[shown])
        reach, more = self.reach(character)
        r_shown = int(self.db.range_of_frame[shown])
        stop = int(self.db.ranges[r_shown][1])
        # (at the end of a window cut only by its length the character had played on: lookup may still)
        extended = request.current_frame is None and r_shown in self._open and shown >= stop - 2
        nxt = now if request.current_frame is not None or extended else None  # lookup's continuation
        clock = float(character.clock)
        keep_s = float(request.settings.reselect_history_s)
        self._history = [(f, t) for f, t in self._history if clock - t < keep_s]
        # replace(request, current_frame=nxt, history=...), filled at once (the request is already checked)
        asked = _NEW(SearchRequest)
        asked.__dict__.update({**request.__dict__, "current_frame": nxt,
                               "history": _normalise_history([(f, clock - t) for f, t in self._history])})
        found = search(self.report_db, asked, backend=character.settings.search_backend)
        best = int(found.frame)
        if best < 0:  # nothing survives the rules: hold on where we are
            best = now
        jump = not found.kept_current and best != nxt
        if jump:
            self._history.append((best, clock))
        if not jump and not extended and request.tags == self._window_tags and stop - shown >= reach:
            # Playing on with the frames the character can reach before the next search already in the buffer:
            # it stays as it is.
            return _replaced(found, frame=shown, kept_current=True, status=CONTINUE,
                             range_index=int(character.range_index), time=float(character.time))
        # Range 0 plays on from the shown frame (a jump's inertialization starts there: its first two frames);
        # range 1 is the answer. Playing on, the window covers CONTINUE_INTERVALS more (the next searches keep it).
        self._install(character, self._window([now, best] if jump else [now], request.tags,
                                              [2, reach] if jump else [more]))
        character.range_index, character.time = 0, frac
        target = int(self.db.ranges[1][0]) if jump else 0
        return _replaced(found, frame=target, kept_current=not jump, status=JUMP if jump else CONTINUE,
                         range_index=1 if jump else 0, time=0.0 if jump else frac)

    def report_later(self, frame: int) -> tuple[int, int, float]:
        """`report(frame)`: a look-up here, so never deferred."""
        return self.report(frame)

    def report(self, frame: int) -> tuple[int, int, float]:
        """(db_frame, range, time) of an output frame: the database frame the buffer frame decompresses."""
        found = self._reported.get(frame)  # (kept per buffer, as LearnedSource.report)
        if found is None:
            f = int(self._origin[frame])
            r = int(self.report_db.range_of_frame[f])
            found = self._reported[frame] = f, r, (f - int(self.report_db.ranges[r][0])) / self.fps
        return found


def learned_source(learned: Any, db: MotionDatabase | None) -> LearnedSource:
    """The source a character's `learned=` asks for: a LearnedModel runs full learned MM, a
    DecompressorOnly(model) the decompressor-only mode."""
    from engine.learned.model import DecompressorOnly

    if isinstance(learned, DecompressorOnly):
        return DecompressorSource(learned.model, db)
    return LearnedSource(learned, db)
