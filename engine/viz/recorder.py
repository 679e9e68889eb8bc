"""Record a character's frames and export them: `Recorder` (frames in; BVH, glTF binary, npz out).

    rec = Recorder(engine.db.skeleton, fps=30, db=engine.db)
    for _ in range(90):
        out = hero.update(1 / 30, inputs)
        rec.add(out, character=hero)
    rec.save_bvh("run.bvh"); rec.save_glb("run.glb"); rec.save_npz("run.npz")

Every FrameOutput (of a `Character` or a graph character) holds the shown pose in the skeleton's
local space with the root joints in world space, which is what BVH and glTF store; `save_npz` writes
the viewer's run format (`frames.npz`: t, joint_names, parents, global_positions, the root path, the
trajectories, db_frame, range_index, state, searched, jumped), so `write_run_dir` / `statematch view`
read it. Given the database (`db=`) and the character (`add(out, character=hero)`), each search event
also carries what the viewer's search debugger shows: clip and time, cost per channel, biases, discards,
the request and the ranked candidates (engine.viz.search_info).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from engine.core.errors import StatematchError
from engine.motion.clip import Clip
from engine.motion.skeleton import Skeleton


class Recorder:
    """Collects frames of one character at a fixed rate `fps` (see the module docstring)."""

    def __init__(self, skeleton: Skeleton, fps: float, *, name: str = "run", db: Any = None,
                 candidates: int = 5) -> None:
        if not fps > 0:
            raise StatematchError(f"a recording needs a positive fps, got {fps}")
        self.db = db  # with the database, search events get the debugger's fields (engine.viz.search_info)
        self.candidates = int(candidates)
        self.skeleton = skeleton
        self.fps = float(fps)
        self.name = name
        self._rows: dict[str, list[Any]] = {k: [] for k in (
            "t", "local_rotations", "local_positions", "global_positions", "root_positions", "root_yaw",
            "sim_positions", "desired_trajectory", "matched_trajectory", "db_frame", "range_index", "state",
            "searched", "jumped")}
        self.events: list[dict[str, Any]] = []

    def __len__(self) -> int:
        return len(self._rows["t"])

    def add(self, out: Any, *, t: float | None = None, state: str | None = None, character: Any = None) -> None:
        """Append one FrameOutput (`t`: its time, default frame count / fps; `state`: the graph state).

        character: the Character or graph character that produced `out`: its state is recorded (unless
        `state` is given) and, when the recorder has a `db`, a search event also keeps the search's
        request and its ranked candidates (`best`, `near_misses`)."""
        if character is not None and state is None:
            state = getattr(character, "state", None) if isinstance(getattr(character, "state", None), str) else None
        j = self.skeleton.num_joints
        if np.shape(out.local_rotations) != (j, 4):
            raise StatematchError(f"frame pose has shape {np.shape(out.local_rotations)}, not ({j}, 4) of the skeleton")
        time = len(self) / self.fps if t is None else float(t)
        r = self._rows
        r["t"].append(time)
        r["local_rotations"].append(np.array(out.local_rotations, dtype=np.float64))
        r["local_positions"].append(np.array(out.local_positions, dtype=np.float64))
        r["global_positions"].append(np.array(out.global_positions, dtype=np.float32))
        r["root_positions"].append(np.array(out.root_position, dtype=np.float64))
        r["root_yaw"].append(float(out.root_yaw))
        r["sim_positions"].append(np.array(out.sim_position, dtype=np.float64))
        r["desired_trajectory"].append(np.array(out.trajectory, dtype=np.float64))
        r["matched_trajectory"].append(np.array(out.matched_trajectory, dtype=np.float64))
        r["db_frame"].append(int(out.db_frame))
        r["range_index"].append(int(out.range_index))
        r["state"].append(state or "")
        r["searched"].append(bool(out.searched))
        r["jumped"].append(bool(out.jumped))
        for e in out.events:
            event = {"t": time, "frame": len(self) - 1, **e}
            if e.get("type") == "search" and self.db is not None and getattr(out, "search", None) is not None:
                event.update(self._search_fields(out.search, character))
                if out.search.frame >= 0:
                    from engine.viz.search_info import ghost_pose

                    event["ghost"] = ghost_pose(self.db, int(out.search.frame), out.root_position, out.root_rotation)
            self.events.append(event)

    def _search_fields(self, result: Any, character: Any) -> dict[str, Any]:
        from engine.viz.search_info import candidate_fields, request_fields, search_summary

        fields = {k: v for k, v in search_summary(result, self.db).items() if k != "frame"}
        inner = getattr(character, "character", character)
        request = getattr(inner, "last_request", None)
        if request is not None:
            kept = request_fields(request)
            if kept is not None:
                fields["request"] = kept
            if self.candidates > 0 and result.channel_costs:
                fields.update(candidate_fields(self.db, request, self.candidates))
        return fields

    @classmethod
    def from_arrays(cls, skeleton: Skeleton, fps: float, local_rotations: Any, local_positions: Any, *,
                    name: str = "run") -> "Recorder":
        """A recording of poses only ((F, J, 4) rotations, (F, J, 3) positions), e.g. a run record's."""
        rec = cls(skeleton, fps, name=name)
        rec._rows["local_rotations"] = list(np.asarray(local_rotations, dtype=np.float64))
        rec._rows["local_positions"] = list(np.asarray(local_positions, dtype=np.float64))
        rec._rows["t"] = list(np.arange(len(rec._rows["local_rotations"])) / rec.fps)
        return rec

    def clip(self) -> Clip:
        """The recorded poses as a Clip (what BVH and glTF export)."""
        if not len(self._rows["local_rotations"]):
            raise StatematchError("nothing recorded yet", hint="add frames with Recorder.add(out)")
        return Clip(self.skeleton, self.fps, np.stack(self._rows["local_rotations"]),
                    np.stack(self._rows["local_positions"]), name=self.name)

    def save_bvh(self, path: str | Path) -> Path:
        from engine.motion.bvh import save_bvh

        path = Path(path)
        save_bvh(self.clip(), path)
        return path

    def save_glb(self, path: str | Path) -> Path:
        from engine.viz.gltf import save_glb

        return save_glb(self.clip(), path)

    def arrays(self) -> dict[str, np.ndarray]:
        """The run arrays (the viewer's frames.npz format); poses-only recordings give the pose arrays."""
        r = self._rows
        clip = self.clip()
        out: dict[str, np.ndarray] = {
            "t": np.asarray(r["t"], dtype=np.float64), "joint_names": np.asarray(self.skeleton.names, dtype=str),
            "parents": np.asarray(self.skeleton.parents, dtype=np.int64),
            "global_positions": (np.stack(r["global_positions"]) if r["global_positions"]
                                 else clip.global_positions().astype(np.float32)),
        }
        if r["root_positions"]:
            for key in ("root_positions", "root_yaw", "sim_positions", "desired_trajectory", "matched_trajectory",
                        "db_frame", "range_index", "searched", "jumped"):
                out[key] = np.asarray(r[key])
            if any(r["state"]):
                out["state"] = np.asarray(r["state"], dtype=str)
        return out

    def save_npz(self, path: str | Path) -> Path:
        """The run arrays in one compressed .npz (no pickle)."""
        path = Path(path)
        np.savez_compressed(path, **self.arrays())
        return path

    def save_run(self, out_dir: str | Path, metrics: dict[str, Any] | None = None) -> Path:
        """A run directory the viewer reads (frames.npz, events.jsonl, metrics.json) plus motion.bvh."""
        from engine.viz.rundir import write_run_dir

        out = write_run_dir(out_dir, self.arrays(), self.events, metrics or {})
        self.save_bvh(out / "motion.bvh")
        return out


__all__ = ["Recorder"]
