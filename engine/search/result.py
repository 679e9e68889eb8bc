"""What a search found and why: the explainable record every backend returns."""

from __future__ import annotations

import math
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
        # Reached only for a name missing from the instance dict: a batch result (see PENDING) whose dict
        # fields are not filled yet fills them here, on the first read of any of them (or of the record as a
        # whole: equality, repr, asdict, copy, pickle), so every reader sees the same record.
        _fill(self)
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
# A batch result (`fast.search_fast_groups`) leaves its dict fields (`channel_costs`, `bias`, `discarded`) out of
# its instance dict and holds PENDING: source and PENDING_INDEX: index instead (two entries, not a tuple: one
# object fewer per result for the garbage collector to count); the first read of any of them (or of the record
# as a whole: equality, repr, asdict, copy, pickle) fills them from source.explain(index). A batch answers
# thousands of queries whose callers read mostly frame, status and cost, and building three dicts per query
# cost as much as half the compiled search; the record is the same to every reader (type, fields, equality,
# repr, frozen; `vars` too once read).
PENDING = "_pending"
PENDING_INDEX = "_pending_index"
_FIELDS = tuple(f.name for f in fields(SearchResult))


def _fill(r: SearchResult) -> None:
    d = r.__dict__
    pending = d.get(PENDING)
    if pending is None:
        return
    values = pending.explain(d[PENDING_INDEX])
    # One new dict, in the field order an eager record has, swapped in whole (a reader never sees it half-built).
    object.__setattr__(r, "__dict__", {name: d[name] if name in d else values[name] for name in _FIELDS})


def no_candidate(
    current: int | None, considered: int, discarded: dict[str, int], evaluated: int, backend: str,
    range_index: int, time: float,
) -> SearchResult:
    frame = -1 if current is None else current
    return SearchResult(
        frame=frame,
        status=NO_CANDIDATE,
        kept_current=current is not None,
        cost=math.inf,
        channel_costs={},
        bias={},
        continuing_cost=None,
        considered=considered,
        candidates=0,
        evaluated=evaluated,
        discarded=discarded,
        range_index=range_index,
        time=time,
        backend=backend,
    )
