"""The learned-motion-matching model file: three small networks as plain arrays, with a JSON header.

One `.npz` (never pickled), like the database store: `header` is UTF-8 JSON (format name and version,
the database's schema hash and a hash of its features, fps, skeleton, feature layout, latent size, the
pose layout, the subsets the projector is conditioned on, and every layer's shape); every other entry
is a float32 array named `<network>.<layer>.weight|bias` or a normalisation vector.

Networks (inference in `engine.learned.inference`, training in `engine.learned.train`):
- decompressor: features x (D) + latent z (L) -> pose vector (rotations as two matrix columns,
  positions, root velocity and yaw rate in the root's frame, foot contacts), normalised by y_mean/y_std;
- stepper: (x, z) -> the change of (x, z) over one database frame;
- projector: query (D) + one-hot subset (S) -> (x, z) of the nearest database frame in that subset.
The file also keeps the training-only compressor (to retrain later stages with `--init`); the runtime
never reads it and the memory table does not count it.
"""

from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from engine.core.errors import StatematchError
from engine.learned.kernels import mlp_rows as _mlp_rows
from engine.learned.kernels import pack_layers as _pack_layers

FORMAT_NAME = "statematch-learned-model"
JUMP_LANDINGS = ("codebook", "projector")  # header "jump_landing" (absent: "codebook", the rule before it)
FORMAT_VERSION = 2  # 2: the membership set is int8 codes with a per-column scale and offset
NETWORKS = ("decompressor", "stepper", "projector")
CODEBOOK_ARRAYS = ("codebook_states", "codebook_members")  # the runtime reads these together or not at all
MEMBERSHIP_ARRAYS = ("membership_features", "membership_scale", "membership_offset", "membership_labels",
                     "membership_centroids", "membership_cell_starts")

F32 = npt.NDArray[np.float32]
COMPILED_ROWS = 4  # up to this many rows an Mlp runs the compiled kernel; more go to numpy's BLAS


class ModelError(StatematchError):
    """A learned model file that cannot be read, or that does not fit the database it is used with."""


@dataclass(frozen=True, eq=False)
class Mlp:
    """A feed-forward network: `layers` of (weight (in, out), bias (out,)); ReLU between layers, none
    after the last."""

    layers: tuple[tuple[F32, F32], ...]

    def __post_init__(self) -> None:
        flat, meta = _pack_layers(self.layers)  # the layers packed for the compiled forward pass
        object.__setattr__(self, "packed", (flat, meta))

    @property
    def nbytes(self) -> int:
        return int(sum(w.nbytes + b.nbytes for w, b in self.layers))

    @property
    def shapes(self) -> list[list[int]]:
        return [list(w.shape) for w, _ in self.layers]

    def __call__(self, x: npt.ArrayLike) -> F32:
        h = np.asarray(x, dtype=np.float32)
        if self.layers and h.shape[-1:] != (self.layers[0][0].shape[0],):
            raise ValueError(f"this network takes rows of {self.layers[0][0].shape[0]} inputs, got shape {h.shape}")
        if self.layers and (h.ndim == 1 or (h.ndim == 2 and len(h) <= COMPILED_ROWS)):
            flat, meta = self.packed  # a few rows: compiled, which beats BLAS's per-call overhead here
            rows = np.ascontiguousarray(h.reshape(-1, h.shape[-1]))
            out = _mlp_rows(rows, flat, meta, np.empty((len(rows), int(meta[-1, 2])), dtype=np.float32))
            return out.reshape(h.shape[:-1] + (out.shape[1],))
        last = len(self.layers) - 1
        for i, (w, b) in enumerate(self.layers):
            h = h @ w + b
            if i < last:
                np.maximum(h, 0.0, out=h)
        return h


@dataclass(frozen=True, eq=False)
class LearnedModel:
    """A loaded model file: header, the three networks and their normalisation vectors.

    x_scale (D,) / z_mean, z_scale (L,): the stepper and projector work on (x / x_scale, (z - z_mean) /
    z_scale); y_mean / y_std (Y,): the decompressor's output normalisation; start (D + L,): the state a
    character starts from; state_lo / state_hi: the bounds the stepper's state is kept in (the data's
    range plus 10 %); compressor.*: the training-only encoder (not needed at runtime);
    codebook_states (U, D + L) / codebook_members (U, S) uint8: the subset codebook, normalised states of a
    few frames per subset and which subsets each lies in (the runtime snaps jumps onto it);
    membership_* : the membership set (engine.learned.membership), with which the runtime keeps
    rollouts inside the active subset; latents (F, L): every database frame's latent (the
    decompressor-only mode's).
    """

    header: dict[str, Any]
    decompressor: Mlp
    stepper: Mlp
    projector: Mlp
    arrays: dict[str, F32] = field(default_factory=dict)

    @property
    def num_features(self) -> int:
        return int(self.header["num_features"])

    @property
    def latent_size(self) -> int:
        return int(self.header["latent_size"])

    @property
    def subsets(self) -> tuple[str, ...]:
        """The normalised tag queries the projector is conditioned on ("" is every frame)."""
        return tuple(self.header["subsets"])

    def anchored(self) -> "LearnedModel":
        """The same model run *anchored*: at every search that keeps playing, the stepper restarts from
        the active subset's codebook state nearest to the shown one (better tag compliance, more jumps)."""
        from dataclasses import replace

        return replace(self, header={**self.header, "anchored": True})

    def landing_on_projector(self, on: bool = True) -> "LearnedModel":
        """The same model with jumps landing on the projector's own answer wherever its rollout stays in the
        active subset as long as a snapped one must (else on the codebook, as before; docs/learned.md,
        "LaFAN1 quality, tenth pass"): the header's `jump_landing`, "projector" or "codebook"."""
        from dataclasses import replace

        return replace(self, header={**self.header, "jump_landing": JUMP_LANDINGS[1] if on else JUMP_LANDINGS[0]})

    def extra_mlp(self, name: str) -> Mlp | None:
        """A network kept among the arrays (`name.<i>.weight|bias`: the training-only compressor),
        or None when the file has none."""
        layers = []
        while f"{name}.{len(layers)}.weight" in self.arrays:
            i = len(layers)
            layers.append((self.arrays[f"{name}.{i}.weight"], self.arrays[f"{name}.{i}.bias"]))
        return Mlp(tuple(layers)) if layers else None

    def nbytes(self, *names: str) -> int:
        """Bytes of the named networks (or arrays) as stored: float32 weights and biases."""
        total = 0
        for name in names:
            net = getattr(self, name, None) if name in NETWORKS else None
            total += net.nbytes if isinstance(net, Mlp) else int(self.arrays[name].nbytes)
        return total

    def save(self, path: str | Path) -> None:
        save_model(self, path)


@dataclass(frozen=True, eq=False)
class DecompressorOnly:
    """Asks a character for the decompressor-only mode: `Character(db, learned=DecompressorOnly(model))`
    keeps the database's features (and the lookup search over them) and the model's latents, and
    decompresses the poses it plays; the stepper and projector are not used."""

    model: LearnedModel


def _mlp_arrays(name: str, net: Mlp) -> dict[str, F32]:
    out = {}
    for i, (w, b) in enumerate(net.layers):
        out[f"{name}.{i}.weight"] = np.ascontiguousarray(w, dtype=np.float32)
        out[f"{name}.{i}.bias"] = np.ascontiguousarray(b, dtype=np.float32)
    return out


def save_model(model: LearnedModel, path: str | Path) -> None:
    """Write the model to one `.npz` (no pickle) with the JSON header inside; layer shapes are recorded."""
    header = dict(model.header)
    header.update({"format": FORMAT_NAME, "format_version": FORMAT_VERSION,
                   "layers": {n: getattr(model, n).shapes for n in NETWORKS}})
    arrays: dict[str, Any] = {}
    for name in NETWORKS:
        arrays.update(_mlp_arrays(name, getattr(model, name)))
    arrays.update({k: np.ascontiguousarray(v, dtype=_stored_dtype(v)) for k, v in model.arrays.items()})
    arrays["header"] = np.frombuffer(json.dumps(header, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    path = Path(path)
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)


def _stored_dtype(v: Any) -> Any:
    """float arrays as float32; the integer arrays (the membership set's int8 codes, labels) as they are."""
    v = np.asarray(v)
    return v.dtype if v.dtype.kind in "iub" else np.float32


def load_model(path: str | Path) -> LearnedModel:
    """Read a model written by `save_model` (or `statematch learn`). Problems raise ModelError."""
    path = Path(path)
    hint = "train one with `statematch learn DB -o MODEL.npz`"
    if not path.is_file():
        raise ModelError(f"no learned model at {path}", path=str(path), hint=hint)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, zlib.error, EOFError) as error:
        raise ModelError(f"{path} is not a readable .npz model ({error})", path=str(path), hint=hint) from None
    if "header" not in arrays:
        raise ModelError(f"{path} is not a statematch learned model (it has no header)", path=str(path), hint=hint)
    try:
        header = json.loads(arrays.pop("header").tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ModelError(f"{path}: its header is not valid JSON ({error})", path=str(path), hint=hint) from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise ModelError(f"{path} is not a statematch learned model", path=str(path), hint=hint)
    if header.get("format_version") != FORMAT_VERSION:
        raise ModelError(f"{path} has model format version {header.get('format_version')}; this statematch "
                         f"reads version {FORMAT_VERSION}", path=str(path), hint="retrain it with `statematch learn`")
    _check_jump_landing(header, path)
    nets = {}
    try:
        for name in NETWORKS:
            shapes = header["layers"][name]
            layers = []
            for i, shape in enumerate(shapes):
                w, b = arrays.pop(f"{name}.{i}.weight"), arrays.pop(f"{name}.{i}.bias")
                if list(w.shape) != list(shape) or b.shape != (shape[1],):
                    raise ModelError(f"{path}: {name} layer {i} has shape {list(w.shape)}, header says {shape}",
                                     path=str(path), hint=hint)
                layers.append((w.astype(np.float32), b.astype(np.float32)))
            nets[name] = Mlp(tuple(layers))
    except KeyError as error:
        raise ModelError(f"{path}: the model lacks {error}", path=str(path), hint=hint) from None
    for group in (CODEBOOK_ARRAYS, MEMBERSHIP_ARRAYS):
        missing = [n for n in group if n not in arrays]
        if missing and len(missing) < len(group):
            raise ModelError(f"{path}: the model has {group[0].split('_')[0]} arrays but lacks {', '.join(missing)}",
                             path=str(path), hint=hint)
    return LearnedModel(header, nets["decompressor"], nets["stepper"], nets["projector"],
                        {k: v.astype(_stored_dtype(v)) for k, v in arrays.items()})


def _check_jump_landing(header: dict[str, Any], path: Path) -> None:
    """ModelError unless the header's "jump_landing" is one of JUMP_LANDINGS (absent reads as the codebook)."""
    landing = header.get("jump_landing", JUMP_LANDINGS[0])
    if landing not in JUMP_LANDINGS:
        raise ModelError(f"{path}: header jump_landing is {landing!r}; allowed: {', '.join(JUMP_LANDINGS)}",
                         path=str(path), hint=f"retrain with --jump-landing {'|'.join(JUMP_LANDINGS)}, "
                              "or call LearnedModel.landing_on_projector()")


def check_database(model: LearnedModel, db: Any, where: str = "the learned model") -> None:
    """ModelError unless `db` has the feature layout (and schema hash) the model was trained on."""
    from engine.database.store import layout_to_json

    if layout_to_json(db.feature_layout) != model.header["feature_layout"]:
        raise ModelError(f"{where} was trained on a different feature layout than this database's",
                         hint="retrain it on this database with `statematch learn`")
    want, have = model.header.get("schema_hash", ""), db.header.get("schema_hash", "")
    if want and have and want != have:
        raise ModelError(f"{where} was trained on a database with schema hash {want[:12]}, this one has {have[:12]}",
                         hint="retrain it on this database with `statematch learn`")
