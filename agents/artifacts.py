"""Saved agents: a model, its observation normalization and a checksummed sidecar, written
atomically and read back without unpickling anything.

A bundle with stem ``S`` is three files:

* ``S.zip``: stable-baselines3's own model file. It is only ever read weights-only
  (``set_parameters``: ``torch.load(weights_only=True)``, the pickled ``data`` entry skipped).
* ``S.vecnormalize.npz``: the VecNormalize running statistics as plain arrays, read with
  ``allow_pickle=False`` (VecNormalize's own ``.pkl`` would execute code when loaded).
* ``S.json``: what the model is (env id and kwargs, hyperparameters, step count) and the
  sha256 of the other two. It is written last, so a bundle without it is incomplete and is
  never loaded; a file whose checksum disagrees with it is refused before it is opened.

Every file goes to a temporary name first and is renamed into place, so a run killed at any
moment leaves each file either whole or absent.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

NORMALIZATION_SUFFIX = ".vecnormalize.npz"
SIDECAR_SUFFIX = ".json"
FORMAT_VERSION = 1


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    try:
        os.chmod(tmp, 0o666 & ~umask)  # as an ordinary file would be, not mkstemp's 0600
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def sha256_of(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def bundle_paths(stem: Path) -> tuple[Path, Path, Path]:
    """``(model zip, normalization npz, sidecar json)`` of the bundle with this stem."""
    stem = Path(stem)
    return (
        stem.with_name(stem.name + ".zip"),
        stem.with_name(stem.name + NORMALIZATION_SUFFIX),
        stem.with_name(stem.name + SIDECAR_SUFFIX),
    )


def stem_of(path: Path) -> Path:
    """The bundle stem of a model zip or sidecar path."""
    path = Path(path)
    for suffix in (".zip", SIDECAR_SUFFIX, NORMALIZATION_SUFFIX):
        if path.name.endswith(suffix):
            return path.with_name(path.name[: -len(suffix)])
    return path


def normalization_arrays(venv: Any) -> dict[str, np.ndarray]:
    """A VecNormalize's running statistics and settings as arrays."""
    return {
        "obs_mean": np.asarray(venv.obs_rms.mean, dtype=np.float64),
        "obs_var": np.asarray(venv.obs_rms.var, dtype=np.float64),
        "obs_count": np.asarray(venv.obs_rms.count, dtype=np.float64),
        "ret_mean": np.asarray(venv.ret_rms.mean, dtype=np.float64),
        "ret_var": np.asarray(venv.ret_rms.var, dtype=np.float64),
        "ret_count": np.asarray(venv.ret_rms.count, dtype=np.float64),
        "clip_obs": np.asarray(venv.clip_obs, dtype=np.float64),
        "clip_reward": np.asarray(venv.clip_reward, dtype=np.float64),
        "epsilon": np.asarray(venv.epsilon, dtype=np.float64),
        "gamma": np.asarray(venv.gamma, dtype=np.float64),
        "norm_obs": np.asarray(venv.norm_obs, dtype=bool),
        "norm_reward": np.asarray(venv.norm_reward, dtype=bool),
    }


def apply_normalization(venv: Any, arrays: dict[str, np.ndarray]) -> None:
    """Copy saved statistics into a VecNormalize."""
    venv.obs_rms.mean = arrays["obs_mean"].copy()
    venv.obs_rms.var = arrays["obs_var"].copy()
    venv.obs_rms.count = float(arrays["obs_count"])
    venv.ret_rms.mean = arrays["ret_mean"].copy()
    venv.ret_rms.var = arrays["ret_var"].copy()
    venv.ret_rms.count = float(arrays["ret_count"])


def save_bundle(stem: Path, model: Any, meta: dict[str, Any], venv_normalize: Any = None) -> dict[str, Any]:
    """Write ``model`` (and the VecNormalize statistics, if any) as a bundle; return its sidecar."""
    zip_path, npz_path, json_path = bundle_paths(stem)
    buffer = io.BytesIO()
    model.save(buffer)
    model_bytes = buffer.getvalue()
    atomic_write_bytes(zip_path, model_bytes)
    sidecar = {
        "format": FORMAT_VERSION,
        **meta,
        "num_timesteps": int(model.num_timesteps),
        "model": zip_path.name,
        "model_sha256": hashlib.sha256(model_bytes).hexdigest(),
        "normalization": None,
        "normalization_sha256": None,
    }
    if venv_normalize is not None:
        buffer = io.BytesIO()
        np.savez(buffer, **normalization_arrays(venv_normalize))
        norm_bytes = buffer.getvalue()
        atomic_write_bytes(npz_path, norm_bytes)
        sidecar["normalization"] = npz_path.name
        sidecar["normalization_sha256"] = hashlib.sha256(norm_bytes).hexdigest()
    atomic_write_bytes(json_path, (json.dumps(sidecar, indent=2, sort_keys=True) + "\n").encode())
    return sidecar


class ModelFileError(ValueError):
    """A model bundle that is missing, incomplete, truncated or altered."""


def read_bundle(path: Path, expected_sha256: dict[str, str] | None = None) -> tuple[dict[str, Any], Path, Path | None]:
    """Check a bundle and return ``(sidecar, model zip, normalization npz or None)``.

    :param path: the model zip, its sidecar, or the stem.
    :param expected_sha256: ``{"model": ..., "normalization": ...}`` to check against instead of
        trusting the sidecar's own (shipped models: the checksums listed in the code).
    :raises ModelFileError: naming the file and what is wrong with it.
    """
    zip_path, npz_path, json_path = bundle_paths(stem_of(Path(path)))
    if not zip_path.is_file():
        raise ModelFileError(f"model file {zip_path} does not exist")
    if not json_path.is_file():
        raise ModelFileError(
            f"model file {zip_path} has no sidecar {json_path.name}: it is incomplete (a save that was cut "
            "short) or not written by rtg; refusing to load it"
        )
    try:
        sidecar = json.loads(json_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise ModelFileError(f"sidecar {json_path} is not valid JSON ({err}); refusing to load the model") from None
    if not isinstance(sidecar, dict) or sidecar.get("format") != FORMAT_VERSION:
        raise ModelFileError(f"sidecar {json_path} is not an rtg model sidecar of format {FORMAT_VERSION}")
    expected = expected_sha256 or {
        "model": sidecar.get("model_sha256"),
        "normalization": sidecar.get("normalization_sha256"),
    }
    actual = sha256_of(zip_path)
    if actual != expected["model"]:
        raise ModelFileError(
            f"model file {zip_path} does not match its checksum (sha256 {actual[:12]}..., expected "
            f"{str(expected['model'])[:12]}...): it is truncated or was altered; refusing to load it"
        )
    norm_path = None
    if sidecar.get("normalization") is not None or expected.get("normalization") is not None:
        if not npz_path.is_file():
            raise ModelFileError(f"normalization file {npz_path} of model {zip_path} does not exist")
        actual = sha256_of(npz_path)
        if actual != expected.get("normalization"):
            raise ModelFileError(
                f"normalization file {npz_path} does not match its checksum (sha256 {actual[:12]}...): "
                "it is truncated or was altered; refusing to load it"
            )
        norm_path = npz_path
    return sidecar, zip_path, norm_path


def load_normalization_arrays(path: Path) -> dict[str, np.ndarray]:
    """The arrays of a normalization file, read without unpickling."""
    with np.load(path, allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


def complete_bundles(folder: Path) -> list[tuple[int, Path]]:
    """``(steps, stem)`` of every bundle in ``folder`` whose sidecar is an rtg sidecar and whose
    model file is there, most steps first (``run.json`` and the like are not bundles)."""
    found = []
    for json_path in Path(folder).glob("*" + SIDECAR_SUFFIX):
        try:
            sidecar = json.loads(json_path.read_text())
            steps = int(sidecar["num_timesteps"])
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            continue
        stem = stem_of(json_path)
        if sidecar.get("format") == FORMAT_VERSION and bundle_paths(stem)[0].is_file():
            found.append((steps, stem))
    return sorted(found, key=lambda item: item[0], reverse=True)


def latest_bundle(folder: Path) -> Path | None:
    """The stem of the complete bundle with the most steps in ``folder``."""
    bundles = complete_bundles(folder)
    return bundles[0][1] if bundles else None
