"""What a search found and why: the explainable record every backend returns."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

# status values
JUMP = "jump"
CONTINUE = "continue"
NO_CANDIDATE = "no_candidate"


@dataclass(frozen=True)
class SearchResult:
    """The outcome of one search.

    frame: the frame to play (the current frame when continuing, or when nothing survives and a
    current frame was given; -1 when nothing survives and there is none); status: "jump",
    "continue" or "no_candidate"; kept_current: the player keeps its current pose (continue, or
    no candidate with a current frame); cost: total cost of `frame` (inf for no candidate) =
    sum(channel_costs) + sum(bias); channel_costs: weighted squared distance per feature channel;
    bias: the additive terms — `favour_tags` ((multiplier - 1) * distance, the multiplier including
    `truncated_future_cost`'s factor), `cost_bias` (the frame's mark) and `continuing_pose_bias` (only when
    continuing); continuing_cost: cost of continuing (bias included) when continuing was allowed, else None;
    considered: frames in the database;
    candidates: frames left after every rule; evaluated: frames whose cost the backend computed;
    discarded: frames removed per rule (each counted under its first rule); range_index and time:
    where `frame` lies (range -1 and time nan when frame is -1); backend: which backend answered.
    """

    frame: int
    status: str
    kept_current: bool
    cost: float
    channel_costs: dict[str, float]
    bias: dict[str, float]
    continuing_cost: float | None
    considered: int
    candidates: int
    evaluated: int
    discarded: dict[str, int]
    range_index: int
    time: float
    backend: str

    def __getattr__(self, name: str) -> Any:
        # Reached only for a name missing from the instance dict: a batch result (see PENDING) whose fields
        # are not all filled yet fills them here, on the first read of any of them (or of the record as a
        # whole: equality, repr, asdict, copy, pickle), so every reader sees the same record.
        _fill(self, name)
        return object.__getattribute__(self, name)  # the field now, or the usual AttributeError

    def __getstate__(self) -> dict[str, Any]:
        _fill(self)
        return self.__dict__

    @property
    def found(self) -> bool:
        """True when a candidate (a jump or the continuation) answered the search."""
        return self.status != NO_CANDIDATE

    @property
    def jumped(self) -> bool:
        return self.status == JUMP

    def describe(self) -> str:
        """A small aligned table of the result, for tuning weights and rules."""
        head = f"search [{self.backend}]: "
        if self.status == NO_CANDIDATE:
            head += "no candidate survived"
            head += f"; keeping current frame {self.frame}" if self.frame >= 0 else "; no frame to play"
        else:
            verb = "continue" if self.status == CONTINUE else "jump to"
            head += f"{verb} frame {self.frame} (range {self.range_index}, t={self.time:.3f}s), cost {self.cost:.6g}"
        lines = [head]
        rows: list[tuple[str, str]] = []
        total = sum(self.channel_costs.values())
        for name, value in self.channel_costs.items():
            share = f"{100.0 * value / total:5.1f}%" if total > 0 else "     -"
            rows.append((name, f"{value:12.6f}  {share}"))
        for name, value in self.bias.items():
            rows.append((f"bias: {name}", f"{value:12.6f}"))
        if self.channel_costs or self.bias:
            rows.append(("total", f"{self.cost:12.6f}"))
        if self.continuing_cost is not None and self.status == JUMP:
            rows.append(("continuing would cost", f"{self.continuing_cost:12.6f}"))
        rows.append(("considered", f"{self.considered:12d}"))
        for reason, count in self.discarded.items():
            rows.append((f"discarded: {reason}", f"{count:12d}"))
        rows.append(("candidates", f"{self.candidates:12d}"))
        rows.append(("evaluated", f"{self.evaluated:12d}"))
        width = max(len(name) for name, _ in rows)
        lines += [f"  {name.ljust(width)}  {value}" for name, value in rows]
        return "\n".join(lines)


def make_result(frame: int, status: str, kept_current: bool, cost: float, channel_costs: dict[str, float],
                bias: dict[str, float], continuing_cost: float | None, considered: int, candidates: int,
                evaluated: int, discarded: dict[str, int], range_index: int, time: float,
                backend: str) -> SearchResult:
    """`SearchResult(...)` (all fields, positionally) for the compiled search paths: the frozen dataclass's
    generated __init__ calls object.__setattr__ per field; filling the instance dict from one literal costs
    a fraction of that (a batch builds one result per query, so it counts). The record is the same (equal,
    frozen, same type). Keep the keys in step with the fields (`tests/search/test_search_fast.py` checks)."""
    r = _NEW(SearchResult)
    r.__dict__.update({
        "frame": frame, "status": status, "kept_current": kept_current, "cost": cost, "channel_costs": channel_costs,
        "bias": bias, "continuing_cost": continuing_cost, "considered": considered, "candidates": candidates,
        "evaluated": evaluated, "discarded": discarded, "range_index": range_index, "time": time,
        "backend": backend})
    return r


_NEW = object.__new__
# A batch result (`fast.search_fast_groups`) holds only the fields a caller acts on (`DECISION_FIELDS`: frame,
# status, kept_current, cost, continuing_cost) in its instance dict, with PENDING: source and PENDING_INDEX: index
# instead of the rest (two entries, not a tuple: one object fewer per result for the garbage collector to count).
# The first read of a diagnostic scalar (`DEFERRED_SCALARS`: considered, candidates, evaluated, range_index, time,
# backend) fills those from source.scalars(index), a cheap read of the batch's arrays; the first read of a dict
# field (`channel_costs`, `bias`, `discarded`) or of the record as a whole (equality, repr, asdict, copy, pickle)
# fills everything from source.explain(index) (the dicts, and the scalars where they still wait). A batch answers
# thousands of queries whose callers read mostly the decision fields: building three dicts per query cost as much
# as half the compiled search, and the six diagnostic scalars a sixth of the batch's own Python (Bandai, 2,000
# character requests). The record is the same to every reader (type, fields, equality, repr, frozen; `vars` too
# once read). A source whose records hold every scalar (the crowd's `_Searches`) needs no `scalars` method, and
# its `explain` gives only the dict fields.
PENDING = "_pending"
PENDING_INDEX = "_pending_index"
_FIELDS = tuple(f.name for f in fields(SearchResult))
DECISION_FIELDS = ("frame", "status", "kept_current", "cost", "continuing_cost")
DEFERRED_SCALARS = ("considered", "candidates", "evaluated", "range_index", "time", "backend")
_DEFERRED_SCALARS = frozenset(DEFERRED_SCALARS)


def _fill(r: SearchResult, name: str | None = None) -> None:
    """Fill a pending record's missing fields: only the deferred scalars when `name` is one of them, else all."""
    d = r.__dict__
    pending = d.get(PENDING)
    if pending is None:
        return
    index = d[PENDING_INDEX]
    scalars = getattr(pending, "scalars", None)  # (a source that holds every scalar has none: fill all below)
    if name in _DEFERRED_SCALARS and scalars is not None:  # (the scalars are missing, else no read comes here)
        # A new dict swapped in whole (a reader never sees it half-built); the dict fields stay pending.
        object.__setattr__(r, "__dict__", {**d, **scalars(index)})
        return
    values = pending.explain(index)  # (the dict fields, and the deferred scalars where the source defers them)
    # One new dict, in the field order an eager record has, swapped in whole.
    object.__setattr__(r, "__dict__", {name: d[name] if name in d else values[name] for name in _FIELDS})
