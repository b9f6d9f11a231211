"""Saved agents: a model, its observation normalization and a checksummed sidecar, written
atomically and read back without unpickling anything.

A bundle with stem ``S`` is three files:

* ``S.zip``: stable-baselines3's own model file. Only its ``.pth`` members are ever read, each
  weights-only (``torch.load(weights_only=True)``); the pickled ``data`` entry is skipped.
* ``S.vecnormalize.npz``: the VecNormalize running statistics as plain arrays, read with
  ``allow_pickle=False`` (VecNormalize's own ``.pkl`` would execute code when loaded).
* ``S.json``: what the model is (env id and kwargs, hyperparameters, step count) and the
  sha256 of the other two. It is written last, so a bundle without it is incomplete and is
  never loaded; a file whose checksum disagrees with it is refused before it is opened.

Every file goes to a temporary name first and is renamed into place, so a run killed at any
moment leaves each file either whole or absent.

A model file may come from anyone, so reading one is bounded before it starts: each file's
size is capped (:data:`MAX_MODEL_BYTES`, :data:`MAX_NORMALIZATION_BYTES`,
:data:`MAX_SIDECAR_BYTES`), the sidecar's JSON nesting too, files are hashed in chunks, and
a zip member's uncompressed size is compared with what its tensors need before it is
decompressed. Nothing read from a bundle names code to import.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import pickle
import re
import stat
import tempfile
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

NORMALIZATION_SUFFIX = ".vecnormalize.npz"
SIDECAR_SUFFIX = ".json"
FORMAT_VERSION = 1

MAX_MODEL_BYTES = 256 * 2**20
"""A model zip larger than this is refused before it is hashed (the shipped ones are 200 kB)."""
MAX_NORMALIZATION_BYTES = 16 * 2**20
MAX_SIDECAR_BYTES = 2**20
MAX_JSON_DEPTH = 32
"""Deepest bracket nesting accepted in a sidecar (ours nest 3 deep)."""
HASH_CHUNK_BYTES = 2**20

NORMALIZATION_KEYS = {
    "obs_mean": "obs",
    "obs_var": "obs",
    "obs_count": "scalar",
    "ret_mean": "scalar",
    "ret_var": "scalar",
    "ret_count": "scalar",
    "clip_obs": "scalar",
    "clip_reward": "scalar",
    "epsilon": "scalar",
    "gamma": "scalar",
    "norm_obs": "flag",
    "norm_reward": "flag",
}
"""The arrays of a normalization file and their kind: per observation element, a float64
scalar or a bool."""


class ModelFileError(ValueError):
    """A model bundle that is missing, incomplete, truncated, altered or not one rtg accepts."""


def _process_umask() -> int:
    # Read once, at import: setting it to read it is a process-wide change that another
    # thread (TensorBoard's writer) could create a file under.
    umask = os.umask(0)
    os.umask(umask)
    return umask


_UMASK = _process_umask()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise _naming(err, path) from err
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # as an ordinary file would be, not mkstemp's 0600
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise _naming(err, path) from err
        raise


def _naming(err: OSError, path: Path) -> OSError:
    """``err`` with ``path`` as its filename: a failed write on an open descriptor (ENOSPC)
    names no file, and the one-line report should."""
    if err.filename is not None:
        return err
    return OSError(err.errno, err.strerror or str(err), str(path))


class LockHeld(OSError):
    """Another process holds the lock."""


def hold_lock(path: Path) -> int | None:
    """Hold ``path`` exclusively (``flock``, non-blocking) until the descriptor is closed or the
    process ends, however it ends. Raises :class:`LockHeld` when another process holds it, and
    the OSError when the file cannot be made; returns None where ``fcntl`` does not exist."""
    try:
        import fcntl
    except ImportError:
        return None
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as err:
        os.close(fd)
        raise LockHeld(err.errno, f"{path} is held by another process") from None
    return fd


def sha256_of(path: Path) -> str:
    """The sha256 of a file, read in chunks of :data:`HASH_CHUNK_BYTES`."""
    return _hash_file(Path(path), None, "file")


def _hash_file(path: Path, limit: int | None, what: str) -> str:
    """Stream-hash ``path``, refusing it if it holds more than ``limit`` bytes: by its size
    first (a sparse 40 GB file costs nothing to refuse) and again while reading (a file that
    grows after the check)."""
    if limit is not None:
        _check_size(path, limit, what)
    digest = hashlib.sha256()
    total = 0
    with open(path, "rb") as handle:
        while chunk := handle.read(HASH_CHUNK_BYTES):
            total += len(chunk)
            if limit is not None and total > limit:
                raise _too_large(path, limit, what)
            digest.update(chunk)
    return digest.hexdigest()


def _first_line(err: BaseException) -> str:
    text = str(err).strip()
    return text.splitlines()[0] if text else type(err).__name__


def _check_size(path: Path, limit: int, what: str) -> None:
    info = path.stat()
    if not stat.S_ISREG(info.st_mode):  # a FIFO or a device would block or never end
        raise ModelFileError(f"{what} {path} is not a regular file; refusing it")
    if info.st_size > limit:
        raise _too_large(path, limit, what)


def _too_large(path: Path, limit: int, what: str) -> ModelFileError:
    return ModelFileError(f"{what} {path} is larger than {limit} bytes, more than any rtg model needs; refusing it")


def read_limited(path: Path, limit: int, what: str) -> bytes:
    """The bytes of ``path``, refused (:class:`ModelFileError`) if there are more than ``limit``."""
    path = Path(path)
    _check_size(path, limit, what)
    with open(path, "rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise _too_large(path, limit, what)
    return data


_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.?)*(?:"|\Z)', re.DOTALL)
"""A JSON string, or an unterminated one running to the end of the text. Every loop step
consumes input and the match cannot fail once started, so this is linear in the text
(a pattern that can fail at an unclosed quote rescans the rest from every later quote)."""
_NOT_BRACKET = re.compile(r"[^\[\]{}]+")


def json_nesting_depth(text: str) -> int:
    """The deepest bracket nesting of ``text`` outside its strings, found without recursion
    (``json.loads`` recurses once per level), in C-speed passes."""
    brackets = _NOT_BRACKET.sub("", _JSON_STRING.sub("", text))
    if not brackets:
        return 0
    codes = np.frombuffer(brackets.encode("ascii"), dtype=np.uint8)
    steps = np.where((codes == ord("[")) | (codes == ord("{")), 1, -1)
    return int(np.cumsum(steps).max())


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def parse_json(data: bytes, path: Path, what: str = "sidecar", max_depth: int = MAX_JSON_DEPTH) -> Any:
    """Parse bounded JSON bytes: depth checked before parsing, NaN and Infinity refused."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ModelFileError(f"{what} {path} is not UTF-8 text ({err.reason}); refusing it") from None
    if json_nesting_depth(text) > max_depth:
        raise ModelFileError(f"{what} {path} nests deeper than {max_depth} levels; refusing it")
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except (ValueError, RecursionError) as err:  # JSONDecodeError is a ValueError
        raise ModelFileError(f"{what} {path} is not valid JSON ({str(err).splitlines()[0]}); refusing it") from None


def check_plain_json(value: Any, where: str, max_depth: int = MAX_JSON_DEPTH) -> None:
    """Refuse anything but JSON's own values (str-keyed dicts, lists, str, finite numbers,
    bools, None), nested at most ``max_depth`` deep. Iterative: no recursion to exhaust."""
    stack = [(value, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > max_depth:
            raise ValueError(f"{where} nests deeper than {max_depth} levels")
        if item is None or isinstance(item, (bool, int, str)):
            continue
        if isinstance(item, float):
            if not math.isfinite(item):
                raise ValueError(f"{where} holds the non-finite number {item!r}")
        elif isinstance(item, list):
            stack.extend((x, depth + 1) for x in item)
        elif isinstance(item, dict):
            for key, x in item.items():
                if not isinstance(key, str):
                    raise ValueError(f"{where} has the non-string key {key!r}")
                stack.append((x, depth + 1))
        else:
            raise ValueError(f"{where} holds {type(item).__name__} {item!r}, not a plain JSON value")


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


_SHA256 = re.compile(r"[0-9a-f]{64}")


def check_sidecar_fields(sidecar: Any, path: Path) -> None:
    """The sidecar's fields are of the types rtg writes, and its env id is one of this
    package's: an id is never resolved through an import of a module it names. The id is left
    in ``sidecar`` as the registry's name (sidecars write ``rough_terrain_gym:ID``; older ones
    the bare ``ID``)."""
    from rough_terrain_gym import envs

    if not isinstance(sidecar, dict) or sidecar.get("format") != FORMAT_VERSION:
        raise ModelFileError(f"sidecar {path} is not an rtg model sidecar of format {FORMAT_VERSION}")
    for key in ("env_id", "env_kwargs", "hyperparams", "rtg", "seed", "total_timesteps", "num_timesteps"):
        if key not in sidecar:
            raise ModelFileError(f"sidecar {path} has no {key!r}")
    env_id = sidecar["env_id"]
    try:
        sidecar["env_id"] = envs.registered_id(env_id)
    except ValueError:
        raise ModelFileError(
            f"sidecar {path} names the environment {env_id!r}, not one of this package's "
            f"{[envs.public_id(i) for i in envs.ENV_IDS]}; refusing it"
        ) from None
    for key in ("env_kwargs", "hyperparams", "rtg"):
        if not isinstance(sidecar[key], dict):
            raise ModelFileError(f"sidecar {path}: {key} must be a mapping, got {sidecar[key]!r:.80}")
    try:
        check_plain_json(sidecar["env_kwargs"], f"sidecar {path}: env_kwargs")
    except ValueError as err:
        raise ModelFileError(str(err)) from None
    bounds = {"seed": (0, 2**32 - 1), "num_timesteps": (0, None), "total_timesteps": (1, None)}
    for key, (low, high) in bounds.items():
        value = sidecar[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
            raise ModelFileError(f"sidecar {path}: {key} must be a whole number >= {low}, got {value!r:.80}")
    if not isinstance(sidecar.get("model_sha256"), str) or not _SHA256.fullmatch(sidecar["model_sha256"]):
        raise ModelFileError(f"sidecar {path}: model_sha256 is not a sha256")
    norm_sha = sidecar.get("normalization_sha256")
    if norm_sha is not None and (not isinstance(norm_sha, str) or not _SHA256.fullmatch(norm_sha)):
        raise ModelFileError(f"sidecar {path}: normalization_sha256 is not a sha256")
    if (sidecar.get("normalization") is None) != (norm_sha is None):
        raise ModelFileError(f"sidecar {path}: normalization and normalization_sha256 disagree")
    reward = sidecar.get("eval_mean_reward")
    if reward is not None and (isinstance(reward, bool) or not isinstance(reward, (int, float))):
        raise ModelFileError(f"sidecar {path}: eval_mean_reward must be a number, got {reward!r:.80}")


def read_sidecar(json_path: Path, expected_sha256: str | None = None) -> dict[str, Any]:
    """Read and check a sidecar: bounded, checked against ``expected_sha256`` (if given) before
    anything in it is parsed, its fields checked (:func:`check_sidecar_fields`)."""
    json_path = Path(json_path)
    data = read_limited(json_path, MAX_SIDECAR_BYTES, "sidecar")
    if expected_sha256 is not None:
        actual = hashlib.sha256(data).hexdigest()
        if actual != expected_sha256:
            raise ModelFileError(
                f"sidecar {json_path} does not match its checksum (sha256 {actual[:12]}..., expected "
                f"{expected_sha256[:12]}...): it was altered; refusing to load the model"
            )
    sidecar = parse_json(data, json_path)
    check_sidecar_fields(sidecar, json_path)
    return sidecar


def read_bundle(path: Path, expected_sha256: dict[str, str] | None = None) -> tuple[dict[str, Any], Path, Path | None]:
    """Check a bundle and return ``(sidecar, model zip, normalization npz or None)``.

    :param path: the model zip, its sidecar, or the stem.
    :param expected_sha256: ``{"model": ..., "normalization": ..., "sidecar": ...}`` to check
        against instead of trusting the sidecar's own (shipped models: the checksums listed in
        the code); ``"sidecar"`` may be left out.
    :raises ModelFileError: naming the file and what is wrong with it.
    """
    from rough_terrain_gym.agents.training import check_sidecar  # the hyperparameter rules live with the config reader

    zip_path, npz_path, json_path = bundle_paths(stem_of(Path(path)))
    if not zip_path.is_file():
        raise ModelFileError(f"model file {zip_path} does not exist")
    if not json_path.is_file():
        raise ModelFileError(
            f"model file {zip_path} has no sidecar {json_path.name}: it is incomplete (a save that was cut "
            "short) or not written by rtg; refusing to load it"
        )
    sidecar = read_sidecar(json_path, (expected_sha256 or {}).get("sidecar"))
    expected = expected_sha256 or {
        "model": sidecar["model_sha256"],
        "normalization": sidecar.get("normalization_sha256"),
    }
    actual = _hash_file(zip_path, MAX_MODEL_BYTES, "model file")
    if actual != expected["model"]:
        raise ModelFileError(
            f"model file {zip_path} does not match its checksum (sha256 {actual[:12]}..., expected "
            f"{str(expected['model'])[:12]}...): it is truncated or was altered; refusing to load it"
        )
    norm_path = None
    if sidecar.get("normalization") is not None or expected.get("normalization") is not None:
        if not npz_path.is_file():
            raise ModelFileError(f"normalization file {npz_path} of model {zip_path} does not exist")
        actual = _hash_file(npz_path, MAX_NORMALIZATION_BYTES, "normalization file")
        if actual != expected.get("normalization"):
            raise ModelFileError(
                f"normalization file {npz_path} does not match its checksum (sha256 {actual[:12]}...): "
                "it is truncated or was altered; refusing to load it"
            )
        norm_path = npz_path
    check_sidecar(sidecar, json_path)
    return sidecar, zip_path, norm_path


def _check_npy_header(path: Path, name: str, member: Any, size: int) -> None:
    """A member's .npy header must describe what rtg writes (a little-endian float64 or bool
    vector or scalar, C order) and no more data than the member holds: numpy allocates the
    claimed array before it reads a byte of it."""
    fmt = np.lib.format
    try:
        version = fmt.read_magic(member)
        header = fmt.read_array_header_1_0(member) if version == (1, 0) else fmt.read_array_header_2_0(member)
    except ValueError as err:
        raise ModelFileError(f"normalization file {path}: {name} has no valid header ({err})") from None
    shape, fortran_order, dtype = header
    if dtype not in (np.dtype("<f8"), np.dtype("|b1")) or fortran_order or len(shape) > 1:
        raise ModelFileError(f"normalization file {path}: {name} is not a float64 or bool vector")
    if int(np.prod(shape, dtype=np.int64)) * dtype.itemsize > size:
        raise ModelFileError(f"normalization file {path}: {name} claims {shape}, more than the file holds")


def load_normalization_arrays(path: Path, obs_shape: tuple[int, ...] | None = None) -> dict[str, np.ndarray]:
    """The arrays of a normalization file, read without unpickling and checked: exactly the
    keys rtg writes, float64 statistics of the observation's shape (when ``obs_shape`` is
    given), finite, variances and counts not negative."""
    path = Path(path)
    wanted = {key + ".npy" for key in NORMALIZATION_KEYS}
    try:
        with zipfile.ZipFile(path) as archive:
            infos = {info.filename: info for info in archive.infolist()}
            if set(infos) != wanted:
                odd = sorted(set(infos) ^ wanted)[0]
                raise ModelFileError(f"normalization file {path} is not rtg's: it has or lacks the array {odd!r}")
            # a compressed member could inflate to far more than the file's size
            if sum(info.file_size for info in infos.values()) > MAX_NORMALIZATION_BYTES:
                raise _too_large(path, MAX_NORMALIZATION_BYTES, "normalization file (uncompressed)")
            for name, info in infos.items():  # numpy allocates what a header claims before it reads
                with archive.open(info) as member:
                    _check_npy_header(path, name, member, info.file_size)
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in NORMALIZATION_KEYS}
    except ModelFileError:
        raise
    except (OSError, EOFError, ValueError, MemoryError, zipfile.BadZipFile, zlib.error, NotImplementedError) as err:
        raise ModelFileError(f"normalization file {path} could not be read ({str(err).splitlines()[0]})") from None
    for key, kind in NORMALIZATION_KEYS.items():
        array = arrays[key]
        dtype = np.bool_ if kind == "flag" else np.float64
        if array.dtype != dtype:
            raise ModelFileError(f"normalization file {path}: {key} is {array.dtype}, not {np.dtype(dtype)}")
        if kind == "obs":
            if array.ndim != 1 or (obs_shape is not None and array.shape != tuple(obs_shape)):
                raise ModelFileError(
                    f"normalization file {path}: {key} has shape {array.shape}, the observation's is {obs_shape}"
                )
        elif array.shape != ():
            raise ModelFileError(f"normalization file {path}: {key} has shape {array.shape}, not a scalar")
        if kind != "flag" and not np.all(np.isfinite(array)):
            raise ModelFileError(f"normalization file {path}: {key} is not finite")
    for key in ("obs_var", "obs_count", "ret_var", "ret_count", "clip_obs", "clip_reward", "epsilon", "gamma"):
        if np.any(arrays[key] < 0):
            raise ModelFileError(f"normalization file {path}: {key} is negative")
    if arrays["obs_mean"].shape != arrays["obs_var"].shape:
        raise ModelFileError(f"normalization file {path}: obs_mean and obs_var differ in shape")
    return arrays


def read_torch_member(zip_path: Path, member: str, max_bytes: int) -> Any:
    """``torch.load(weights_only=True)`` of one ``.pth`` member of a model zip, refused before
    anything is decompressed if the member, or any record inside it, would take more than
    ``max_bytes`` (a deflated member of a few MB can hold GBs of zeros)."""
    import torch

    try:
        with zipfile.ZipFile(zip_path) as archive:
            try:
                info = archive.getinfo(member)
            except KeyError:
                raise ModelFileError(f"model file {zip_path} has no {member}; refusing to load it") from None
            if info.file_size > max_bytes:
                raise ModelFileError(
                    f"model file {zip_path}: {member} holds {info.file_size} bytes, more than the {max_bytes} "
                    "its parameters need; refusing to load it"
                )
            raw = archive.read(info)  # stops at info.file_size, and checks the CRC
        with zipfile.ZipFile(io.BytesIO(raw)) as inner:
            inflated = sum(record.file_size for record in inner.infolist())
    except ModelFileError:
        raise
    except (OSError, EOFError, ValueError, zipfile.BadZipFile, zlib.error, NotImplementedError) as err:
        raise ModelFileError(f"model file {zip_path}: {member} could not be read ({_first_line(err)})") from None
    if inflated > max_bytes:
        raise ModelFileError(
            f"model file {zip_path}: {member} unpacks to {inflated} bytes, more than the {max_bytes} its "
            "parameters need; refusing to load it"
        )
    try:
        return torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:
        raise ModelFileError(
            f"model file {zip_path}: {member} holds pickled objects beyond plain tensors; refusing to load it"
        ) from None
    except Exception as err:  # torch raises RuntimeError, KeyError, ... for a malformed file
        raise ModelFileError(f"model file {zip_path}: {member} could not be read ({_first_line(err)})") from None


def complete_bundles(folder: Path) -> list[tuple[int, Path]]:
    """``(steps, stem)`` of every bundle in ``folder`` whose sidecar is an rtg sidecar and whose
    model file is there, most steps first (``run.json`` and the like are not bundles)."""
    found = []
    for json_path in Path(folder).glob("*" + SIDECAR_SUFFIX):
        try:
            sidecar = parse_json(read_limited(json_path, MAX_SIDECAR_BYTES, "sidecar"), json_path)
            steps = sidecar["num_timesteps"]
        except (OSError, ValueError, KeyError, TypeError):  # ModelFileError is a ValueError
            continue
        if isinstance(steps, bool) or not isinstance(steps, int):
            continue
        stem = stem_of(json_path)
        if sidecar.get("format") == FORMAT_VERSION and bundle_paths(stem)[0].is_file():
            found.append((steps, stem))
    return sorted(found, key=lambda item: item[0], reverse=True)
