"""Hostile model files: each is refused with a one-line ModelFileError, quickly, without
allocating what the file asks for and without importing anything it names, by every reader
(``load_agent``, ``rtg evaluate --policy ppo:``, ``rtg train --resume``)."""

import collections
import hashlib
import io
import json
import pickle
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

from rough_terrain_gym.agents import artifacts
from rough_terrain_gym.agents.artifacts import (
    HASH_CHUNK_BYTES,
    MAX_JSON_DEPTH,
    ModelFileError,
    json_nesting_depth,
    load_normalization_arrays,
    normalization_arrays,
    sha256_of,
)
from rough_terrain_gym.agents.cli import main
from rough_terrain_gym.agents.training import load_agent, load_config, train

ENV = "SRRReconfig-v0"
FAST_S = 10.0
"""Every refusal takes less than this (generous: each is milliseconds of work, and the work it refuses would
take minutes)."""


def _tiny_config(folder: Path, **entry) -> Path:
    config = folder / "ppo.yml"
    hyper = {"n_envs": 1, "n_steps": 32, "batch_size": 32, "n_epochs": 1, "n_timesteps": 64, "normalize": True}
    settings = {"checkpoint_freq": 32, "eval_freq": 32, "eval_episodes": 1}
    config.write_text(yaml.safe_dump({ENV: {**hyper, **entry}, "rtg": {ENV: settings}}))
    return config


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A finished 64-step run: model, best and checkpoint bundles, normalization included."""
    folder = tmp_path_factory.mktemp("tiny")
    return train(ENV, config_path=_tiny_config(folder), out=folder / "runs", progress=False).run_dir


@pytest.fixture
def run(tiny_run, tmp_path):
    """A private copy of the tiny run."""
    return Path(shutil.copytree(tiny_run, tmp_path / tiny_run.name))


def _sidecar(run: Path) -> dict:
    return json.loads((run / "model.json").read_text())


def _write_sidecar(run: Path, sidecar: dict) -> None:
    (run / "model.json").write_text(json.dumps(sidecar))


def _vouch(run: Path) -> None:
    """Make the sidecar's checksums match the files as they are now (a hostile file comes with
    a sidecar that vouches for it)."""
    sidecar = _sidecar(run)
    sidecar["model_sha256"] = sha256_of(run / "model.zip")
    sidecar["normalization_sha256"] = sha256_of(run / "model.vecnormalize.npz")
    _write_sidecar(run, sidecar)


def _replace_member(zip_path: Path, member: str, data: bytes) -> None:
    rebuilt = io.BytesIO()
    with zipfile.ZipFile(zip_path) as src, zipfile.ZipFile(rebuilt, "w") as dst:
        for item in src.infolist():
            dst.writestr(item, data if item.filename == member else src.read(item.filename))
    zip_path.write_bytes(rebuilt.getvalue())


def _refused_by_load_agent(run: Path, match: str) -> str:
    start = time.perf_counter()
    with pytest.raises(ModelFileError, match=re.escape(match)) as info:
        load_agent(run / "model.zip")
    assert time.perf_counter() - start < FAST_S
    message = str(info.value)
    assert len(message.splitlines()) == 1
    return message


def _refused_by_the_cli(argv: list[str], match: str, capsys) -> None:
    start = time.perf_counter()
    code = main(argv)
    assert time.perf_counter() - start < FAST_S
    err = capsys.readouterr().err
    line = err.rsplit("\r", 1)[-1]
    assert code == 2 and "Traceback" not in err and err.count("\n") == 1, err
    assert line.startswith("rtg: error: ") and match in line, err


def _refused_by_resume(run: Path, match: str, capsys) -> None:
    """``rtg train --resume`` of the model: refused in one line before any session starts."""
    record = (run / "run.json").read_text()
    _refused_by_the_cli(["train", ENV, "--resume", str(run / "model.zip"), "--json"], match, capsys)
    assert (run / "run.json").read_text() == record  # no session began
    assert not (run / "monitor" / "session-2").exists()


def _refused_everywhere(run: Path, match: str, capsys, evaluate: bool = True) -> None:
    _refused_by_load_agent(run, match)
    if evaluate:
        argv = ["evaluate", ENV, "--policy", f"ppo:{run / 'model.zip'}", "--episodes", "1"]
        _refused_by_the_cli(argv, match, capsys)
    _refused_by_resume(run, match, capsys)


# ---------------------------------------------------------------------- nothing is imported
EVIL_SOURCE = """
from pathlib import Path
Path({marker!r}).write_text("imported")
"""


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("env_id", "evil:Evil-v0"),
        ("env_id", "evil:SRRReconfig-v0"),
        ("env_id", "rough_terrain_gym.envs:SRRReconfig-v0"),  # our module, but only the public prefix is taken
        ("env_id", "rough_terrain_gym:CartPole-v1"),  # our prefix on an id that is not ours
        ("env_id", "CartPole-v1"),  # registered, but not this package's
        ("env_kwargs", {"entry_point": "evil:Evil"}),
        ("env_kwargs", {"max_episode_steps": 5}),  # gym.make's own, never the env's
        ("env_kwargs", {"render_mode": "human"}),
        ("hyperparams.policy_kwargs", {"activation_fn": "evil.thing"}),
        ("hyperparams.policy_kwargs", {"net_arch": "evil.arch"}),
        ("hyperparams.policy", "evil:Policy"),
    ],
)
def test_nothing_in_a_model_file_chooses_code_to_import(run, tmp_path, monkeypatch, capsys, field, value):
    """An ``evil.py`` in the working directory, on sys.path, that would leave a marker when
    imported: no reader imports it, and no id reaches gym.make before the file is refused."""
    import gymnasium

    cwd = tmp_path / "cwd"
    cwd.mkdir()
    marker = tmp_path / "imported"
    (cwd / "evil.py").write_text(EVIL_SOURCE.format(marker=str(marker)))
    monkeypatch.chdir(cwd)
    monkeypatch.syspath_prepend(str(cwd))
    sidecar = _sidecar(run)
    target, key = (sidecar, field) if "." not in field else (sidecar[field.split(".")[0]], field.split(".")[1])
    target[key] = value
    _write_sidecar(run, sidecar)
    made = []
    original_make = gymnasium.make
    monkeypatch.setattr(gymnasium, "make", lambda env_id, **kw: made.append(env_id) or original_make(env_id, **kw))
    _refused_everywhere(run, "sidecar", capsys)
    assert not marker.exists() and "evil" not in sys.modules
    if field == "env_id":
        assert made == []


def test_sidecar_env_kwargs_must_be_plain_json(run, capsys):
    sidecar_path = run / "model.json"
    text = sidecar_path.read_text().replace('"env_kwargs": {}', '"env_kwargs": {"difficulty": NaN}', 1)
    assert "NaN" in text
    sidecar_path.write_text(text)
    _refused_everywhere(run, "not valid JSON", capsys)


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("2020-01-01", "not a plain JSON value"),  # YAML makes a date of it
        ("!!set {a, b}", "not a plain JSON value"),
        ("!!binary aGVsbG8=", "not a plain JSON value"),
        ("{1: 2}", "non-string key"),
        (".nan", "non-finite"),
    ],
)
def test_config_env_kwargs_must_be_plain_json(tmp_path, value, message):
    path = tmp_path / "ppo.yml"
    path.write_text(f"{ENV}: {{}}\nrtg: {{{ENV}: {{env_kwargs: {{terrain: {value}}}}}}}\n")
    with pytest.raises(ValueError, match=message):
        load_config(ENV, path)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_episode_steps": 3}, "is not an argument of SRRReconfig-v0"),
        ({"render_mode": "human"}, "is not an argument of SRRReconfig-v0"),
        ({"entry_point": "evil:E"}, "is not an argument of SRRReconfig-v0"),
    ],
)
def test_config_env_kwargs_reach_our_constructor_only(tmp_path, kwargs, message):
    path = tmp_path / "ppo.yml"
    path.write_text(yaml.safe_dump({ENV: {}, "rtg": {ENV: {"eval_env_kwargs": kwargs}}}))
    with pytest.raises(ValueError, match=message):
        load_config(ENV, path)


# ---------------------------------------------------------------------- resource exhaustion
def test_hashing_reads_in_bounded_chunks(tmp_path, monkeypatch):
    path = tmp_path / "blob"
    data = np.random.default_rng(0).bytes(3 * HASH_CHUNK_BYTES + 17)
    path.write_bytes(data)
    reads = []
    real_open = open

    class Spy:
        def __init__(self, handle):
            self.handle = handle

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.handle.close()

        def read(self, n=-1):
            reads.append(n)
            return self.handle.read(n)

    monkeypatch.setattr(artifacts, "open", lambda *a, **k: Spy(real_open(*a, **k)), raising=False)
    assert sha256_of(path) == hashlib.sha256(data).hexdigest()
    assert reads and all(0 < n <= HASH_CHUNK_BYTES for n in reads)


@pytest.mark.parametrize("name", ["model.zip", "model.vecnormalize.npz", "model.json"])
def test_a_sparse_40_GB_file_is_refused_by_its_size_at_once(run, capsys, name):
    with open(run / name, "r+b") as handle:
        handle.truncate(40 * 2**30)  # sparse: no disk, but 40 GB to anything that reads it whole
    _refused_everywhere(run, "larger than", capsys)


def test_a_sparse_40_GB_checkpoint_sidecar_does_not_stall_resuming_a_folder(run):
    from rough_terrain_gym.agents.training import _resume_target

    sidecar = run / "checkpoints" / "step_000000064.json"
    with open(sidecar, "r+b") as handle:
        handle.truncate(40 * 2**30)
    start = time.perf_counter()
    assert _resume_target(run) == (run, run / "model")
    assert time.perf_counter() - start < FAST_S


@pytest.mark.parametrize(
    "text",
    [
        "[" * 100_000 + "]" * 100_000,
        '{"format": 1, "env_kwargs": ' + '{"a": ' * (MAX_JSON_DEPTH + 1) + "1" + "}" * (MAX_JSON_DEPTH + 2),
        "[" * 500_000,  # unbalanced
    ],
)
def test_a_deeply_nested_sidecar_is_refused_without_recursing(run, capsys, text):
    (run / "model.json").write_text(text)
    _refused_everywhere(run, "nests deeper", capsys)


@pytest.mark.parametrize(
    ("text", "depth"),
    [
        ("", 0),
        ("1", 0),
        ('[1, [2, {"a": "]]]]"}]]', 3),
        (r'["\"[[[", "\\"]', 1),  # escaped quotes, an escaped backslash before a closing quote
        ('{"a": "unterminated [[[[', 1),
        ('"[' + "[" * 1000, 0),  # all inside an unterminated string
    ],
)
def test_json_nesting_depth_counts_brackets_outside_strings(text, depth):
    assert json_nesting_depth(text) == depth


@pytest.mark.parametrize(
    "text",
    ['"' + '\\"' * 500_000, '"a\\' * 300_000, '"' * 2**20, "[" * 2**20, '["' + "x" * 2**20],
)
def test_json_nesting_depth_is_linear_on_adversarial_text(text):
    start = time.perf_counter()
    json_nesting_depth(text)
    assert time.perf_counter() - start < 5.0  # quadratic work on a megabyte would take hours


HOSTILE_POLICY_KWARGS = [
    ({"net_arch": [60000, 60000]}, "layer widths must be whole numbers 1 to 4096"),
    ({"net_arch": [64] * 9}, "at most 8 layer widths"),
    ({"net_arch": [0]}, "layer widths"),
    ({"net_arch": [-5]}, "layer widths"),
    ({"net_arch": [True]}, "layer widths"),
    ({"net_arch": [64.5]}, "layer widths"),
    ({"net_arch": {"pi": [60000], "vf": [64]}}, "net_arch.pi layer widths"),
    ({"net_arch": {"pi": [64], "qf": [64]}}, "may have pi and vf"),
    ({"net_arch": 64}, "must be a list"),
    ({"net_arch": [4096] * 4}, "parameters, more than"),  # each width allowed, the whole too big
    ({"log_std_init": "big"}, "log_std_init must be a number"),
    ({"ortho_init": "yes"}, "ortho_init must be true or false"),
    ({"activation_fn": "gelu"}, "activation_fn"),
    ({"features_extractor_class": "x"}, "unknown policy_kwargs entry"),
]


@pytest.mark.parametrize(("kwargs", "message"), HOSTILE_POLICY_KWARGS)
def test_policy_kwargs_are_bounded_in_configs_resumes_and_loads(run, tmp_path, capsys, kwargs, message):
    """One rule for a config, a resumed run's sidecar and a loaded model's: refused before the
    policy is built (a [60000, 60000] net would take 14 GB)."""
    config = _tiny_config(tmp_path, policy_kwargs=kwargs)
    with pytest.raises(ValueError, match=re.escape(message)):
        train(ENV, config_path=config, out=tmp_path / "runs", progress=False)
    assert not (tmp_path / "runs").exists()
    sidecar = _sidecar(run)
    sidecar["hyperparams"]["policy_kwargs"] = kwargs
    _write_sidecar(run, sidecar)
    _refused_everywhere(run, message, capsys)


@pytest.mark.parametrize(
    ("hyperparams", "rtg", "message"),
    [
        ({}, {"checkpoint_freq": 0}, "rtg.checkpoint_freq must be a whole number >= 1"),
        ({}, {"eval_episodes": "10"}, "rtg.eval_episodes must be a whole number >= 1"),
        ({}, {"env_kwargs": "terrain=rough"}, "env_kwargs must be a mapping"),
        ({"n_steps": 10**9}, {}, "n_steps must be from 1"),
        ({"n_envs": 100_000}, {}, "n_envs must be from 1 to 256"),
        ({"n_envs": 200, "n_steps": 2**20}, {}, "n_steps * n_envs"),
        ({"gamma": "0.99"}, {}, "gamma must be a number"),
        ({"normalize": "dict(norm_obs=True)"}, {}, "evaluates no strings"),
        ({"batch_size": 1}, {}, "batch_size must be at least 2"),
        ({"use_sde": 1}, {}, "use_sde must be true or false"),
    ],
)
def test_every_setting_a_resume_reads_passes_the_config_rules(run, capsys, hyperparams, rtg, message):
    sidecar = _sidecar(run)
    sidecar["hyperparams"].update(hyperparams)
    sidecar["rtg"].update(rtg)
    _write_sidecar(run, sidecar)
    _refused_everywhere(run, message, capsys)


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("seed", -1, "seed must be a whole number"),
        ("seed", 2**32, "seed must be a whole number"),
        ("seed", "0", "seed must be a whole number"),
        ("seed", True, "seed must be a whole number"),
        ("num_timesteps", -5, "num_timesteps"),
        ("total_timesteps", 0, "total_timesteps"),
        ("total_timesteps", 1.5, "total_timesteps"),
        ("hyperparams", [], "hyperparams must be a mapping"),
        ("env_kwargs", None, "env_kwargs must be a mapping"),
        ("model_sha256", "not hex", "model_sha256 is not a sha256"),
        ("format", 2, "format 1"),
        ("env_id", None, "names the environment"),
    ],
)
def test_sidecar_fields_of_the_wrong_type_are_refused(run, capsys, key, value, message):
    sidecar = _sidecar(run)
    sidecar[key] = value
    _write_sidecar(run, sidecar)
    _refused_everywhere(run, message, capsys)


def _torch_file_with_a_huge_tensor(stream, numel: int, key: str) -> None:
    """A valid torch file of one float32 tensor of ``numel`` elements, written in chunks so
    that crafting it costs no memory."""
    import torch

    class Storage:
        pass

    class Tensor:
        def __reduce__(self):
            return (torch._utils._rebuild_tensor_v2, (Storage(), 0, (numel,), (1,), False, collections.OrderedDict()))

    class Pickler(pickle.Pickler):
        def persistent_id(self, obj):
            return ("storage", torch.FloatStorage, "0", "cpu", numel) if isinstance(obj, Storage) else None

    buffer = io.BytesIO()
    Pickler(buffer, protocol=2).dump(collections.OrderedDict({key: Tensor()}))
    with zipfile.ZipFile(stream, "w", zipfile.ZIP_STORED) as inner:
        inner.writestr("archive/data.pkl", buffer.getvalue())
        inner.writestr("archive/byteorder", "little")
        inner.writestr("archive/version", "3\n")
        with inner.open("archive/data/0", "w", force_zip64=True) as record:
            left = numel * 4
            chunk = bytes(2**20)
            while left:
                record.write(chunk[: min(left, len(chunk))])
                left -= min(left, len(chunk))


def _plant_huge_tensor(run: Path, member: str, numel: int, deflate_outer: bool = True) -> None:
    """Replace ``member`` of the model zip by a deflated torch file holding ``numel`` zeros: a
    few MB on disk that unpack to ``4 * numel`` bytes (the sidecar vouches for it)."""
    model = run / "model.zip"
    rebuilt = run / "rebuilt.zip"
    with zipfile.ZipFile(model) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as dst:
        for item in src.infolist():
            if item.filename == member:
                with dst.open(member, "w", force_zip64=True) as handle:
                    _torch_file_with_a_huge_tensor(handle, numel, "log_std")
            else:
                dst.writestr(item.filename, src.read(item.filename))
    rebuilt.replace(model)
    _vouch(run)


BIG_NUMEL = 2**27
"""512 MiB of float32 zeros (2.3 MB deflated): stable-baselines3's own loader took 4 s and 1 GB
of memory on it before failing."""

MEASURE = """
import json, resource, sys, time
from rough_terrain_gym.agents.artifacts import ModelFileError
from rough_terrain_gym.agents.training import load_agent, train
good, bad, how = sys.argv[1:]
load_agent(good)  # imports and first-call costs out of the measurement
before, start = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter()
try:
    if how == "load":
        load_agent(bad)
    else:
        train("SRRReconfig-v0", resume=bad, progress=False)
    outcome = "loaded"
except ModelFileError as err:
    outcome = str(err)
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(json.dumps({"s": time.perf_counter() - start, "grew_mb": (after - before) / 1024, "outcome": outcome}))
"""


@pytest.mark.slow
@pytest.mark.parametrize(
    ("member", "how"),
    [("policy.pth", "load"), ("policy.pth", "resume"), ("policy.optimizer.pth", "resume")],
)
def test_a_small_zip_of_a_huge_tensor_is_refused_before_it_is_unpacked(run, tmp_path, member, how):
    """Measured in a fresh process (its peak memory is its own): refused in well under a
    second, with its memory grown by far less than the 512 MiB the tensor would take."""
    good = tmp_path / "good"
    shutil.copytree(run, good)
    _plant_huge_tensor(run, member, BIG_NUMEL)
    assert (run / "model.zip").stat().st_size < 8 * 2**20
    proc = subprocess.run(
        [sys.executable, "-c", MEASURE, str(good / "model.zip"), str(run / "model.zip"), how],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert member in result["outcome"] and "more than" in result["outcome"], result
    assert result["s"] < FAST_S and result["grew_mb"] < 100, result


def test_a_member_that_unpacks_past_its_budget_inside_is_refused(run, capsys):
    """The torch file itself stored small, its record deflated: the inner sizes are checked too."""
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w", zipfile.ZIP_DEFLATED) as z:
        with z.open("archive/data/0", "w", force_zip64=True) as record:
            for _ in range(64):
                record.write(bytes(2**20))
    assert len(inner.getvalue()) < 2**20
    _replace_member(run / "model.zip", "policy.pth", inner.getvalue())
    _vouch(run)
    _refused_everywhere(run, "unpacks to", capsys)


class _Payload:
    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (Path(self.marker),))


@pytest.mark.parametrize("member", ["policy.pth", "policy.optimizer.pth"])
def test_a_pickled_pth_member_is_refused_and_never_run(run, tmp_path, capsys, member):
    import torch

    marker = tmp_path / "executed"
    buffer = io.BytesIO()
    torch.save({"log_std": _Payload(str(marker))}, buffer)
    _replace_member(run / "model.zip", member, buffer.getvalue())
    _vouch(run)
    if member == "policy.pth":
        _refused_by_load_agent(run, "pickled objects")
    _refused_by_resume(run, "pickled objects", capsys)
    assert not marker.exists()


def _state_dict_of(run: Path, member: str) -> dict:
    import torch

    with zipfile.ZipFile(run / "model.zip") as z:
        return torch.load(io.BytesIO(z.read(member)), weights_only=True)


def _save_member(run: Path, member: str, obj) -> None:
    import torch

    buffer = io.BytesIO()
    torch.save(obj, buffer)
    _replace_member(run / "model.zip", member, buffer.getvalue())
    _vouch(run)


def _change_policy(kind):
    import torch

    def change(state):
        if kind == "missing":
            state.pop("log_std")
        elif kind == "extra":
            state["extra"] = torch.zeros(1)
        elif kind == "shape":
            state["log_std"] = torch.zeros(7)
        elif kind == "dtype":
            state["log_std"] = state["log_std"].double()
        elif kind == "nan":
            state["log_std"] = torch.full_like(state["log_std"], float("nan"))
        elif kind == "not a tensor":
            state["log_std"] = [0.0] * 5
        return state

    return change


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("missing", "does not hold this policy's parameters"),
        ("extra", "does not hold this policy's parameters"),
        ("shape", "log_std is (7,)"),
        ("dtype", "torch.float64"),
        ("nan", "not finite"),
        ("not a tensor", "log_std is list"),
    ],
)
def test_policy_parameters_that_do_not_fit_are_refused(run, capsys, kind, message):
    _save_member(run, "policy.pth", _change_policy(kind)(_state_dict_of(run, "policy.pth")))
    _refused_everywhere(run, message, capsys)


@pytest.mark.parametrize(
    ("kind", "message"),
    [
        ("shape", "exp_avg of parameter 0 is not a tensor of shape"),
        ("lr", "param_groups lr"),
        ("params", "param_groups do not match"),
        ("state of another", "not of this policy's parameters"),
        ("not adam", "is not Adam's"),
        ("not a mapping", "is not an optimizer state"),
    ],
)
def test_optimizer_state_that_does_not_fit_is_refused_on_resume(run, capsys, kind, message):
    import torch

    state = _state_dict_of(run, "policy.optimizer.pth")
    if kind == "shape":
        state["state"][0]["exp_avg"] = torch.zeros(99)
    elif kind == "lr":
        state["param_groups"][0]["lr"] = "fast"
    elif kind == "params":
        state["param_groups"][0]["params"] = [0]
    elif kind == "state of another":
        state["state"][999] = state["state"][0]
    elif kind == "not adam":
        state["state"][0] = {"momentum_buffer": torch.zeros(5)}
    elif kind == "not a mapping":
        state = [state]
    _save_member(run, "policy.optimizer.pth", state)
    _refused_by_resume(run, message, capsys)


def _rewrite_normalization(run: Path, change, compressed: bool = False) -> None:
    path = run / "model.vecnormalize.npz"
    arrays = load_normalization_arrays(path)
    change(arrays)
    buffer = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buffer, **arrays)
    path.write_bytes(buffer.getvalue())
    _vouch(run)


NORMALIZATION_DAMAGE = {
    "missing key": (lambda a: a.pop("obs_var"), "has or lacks the array 'obs_var.npy'"),
    "extra key": (lambda a: a.update(extra=np.zeros(1)), "has or lacks the array 'extra.npy'"),
    "wrong shape": (lambda a: a.update(obs_mean=np.zeros(7)), "obs_mean has shape (7,)"),
    "wrong dtype": (lambda a: a.update(obs_var=a["obs_var"].astype(np.float32)), "obs_var.npy is not a float64"),
    "flag not bool": (lambda a: a.update(norm_obs=np.asarray(1.0)), "norm_obs is float64"),
    "negative variance": (lambda a: a.update(obs_var=-a["obs_var"]), "obs_var is negative"),
    "not finite": (lambda a: a.update(clip_obs=np.asarray(np.inf)), "clip_obs is not finite"),
    "not a scalar": (lambda a: a.update(epsilon=np.zeros(3)), "epsilon has shape (3,)"),
}


@pytest.mark.parametrize("damage", sorted(NORMALIZATION_DAMAGE))
def test_normalization_arrays_are_checked_for_keys_shapes_and_dtypes(run, capsys, damage):
    change, message = NORMALIZATION_DAMAGE[damage]
    _rewrite_normalization(run, change)
    _refused_everywhere(run, message, capsys)


def test_a_compressed_normalization_file_that_unpacks_too_far_is_refused(run, capsys):
    _rewrite_normalization(run, lambda a: a.update(obs_mean=np.zeros(2**22)), compressed=True)
    _refused_everywhere(run, "larger than", capsys)


@pytest.mark.parametrize("side", ["no file, normalize true", "a file, normalize false"])
def test_normalization_that_disagrees_with_the_settings_is_refused(run, capsys, side):
    """Weights trained on normalized observations would act, silently wrong, on raw ones."""
    sidecar = _sidecar(run)
    if side.startswith("no file"):
        sidecar.update(normalization=None, normalization_sha256=None)
    else:
        sidecar["hyperparams"]["normalize"] = False
    _write_sidecar(run, sidecar)
    _refused_everywhere(run, "normalization file", capsys)


def test_a_pickled_normalization_file_is_refused(run, capsys):
    path = run / "model.vecnormalize.npz"
    arrays = load_normalization_arrays(path)
    arrays["obs_mean"] = np.array([object()] * 31, dtype=object)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path.write_bytes(buffer.getvalue())
    _vouch(run)
    _refused_everywhere(run, "not a float64 or bool vector", capsys)


def test_a_normalization_header_claiming_a_huge_array_is_refused_before_numpy_allocates(run, capsys):
    """numpy allocates the array a .npy header claims before it reads a byte: a 3 kB file whose
    header says 10^12 float64 was a 7.3 TiB MemoryError traceback."""
    from numpy.lib import format as npy

    path = run / "model.vecnormalize.npz"
    arrays = load_normalization_arrays(path)
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        for key, value in arrays.items():
            member = io.BytesIO()
            if key == "obs_mean":
                npy.write_array_header_1_0(member, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
                member.write(b"\0" * 8)
            else:
                np.save(member, value)
            archive.writestr(key + ".npy", member.getvalue())
    path.write_bytes(buffer.getvalue())
    _vouch(run)
    _refused_everywhere(run, "more than the file holds", capsys)


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("vehicle_set", "/etc/hosts"),
        ("vehicle_set", "my_car.yml"),
        ("terrain", "/tmp/profile.csv"),
        ("terrain", "a.CSV"),
    ],
)
def test_a_model_file_may_not_make_rtg_read_local_files(key, value):
    import json

    from rough_terrain_gym.agents.artifacts import check_sidecar_fields
    from rough_terrain_gym.agents.shipped import SHIPPED
    from rough_terrain_gym.agents.training import check_sidecar

    path = SHIPPED["HighSpeedTraverse-v0"].folder / "best.json"
    sidecar = json.loads(path.read_text())
    sidecar["env_kwargs"] = {**sidecar["env_kwargs"], key: value}
    check_sidecar_fields(sidecar, path)
    with pytest.raises(ModelFileError, match=f"{key} .*(shipped set|names a file)"):
        check_sidecar(sidecar, path)


def test_normalization_arrays_round_trip(tmp_path):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]))
    arrays = normalization_arrays(venv)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    path = tmp_path / "n.npz"
    path.write_bytes(buffer.getvalue())
    loaded = load_normalization_arrays(path, (31,))
    assert set(loaded) == set(arrays)
    for key in arrays:
        np.testing.assert_array_equal(loaded[key], arrays[key])


def test_policy_parameter_count_matches_what_stable_baselines3_builds():
    import gymnasium as gym
    from stable_baselines3.common.policies import ActorCriticPolicy

    from rough_terrain_gym.agents.training import policy_parameter_count

    env = gym.make(ENV)
    for kwargs in ({}, {"net_arch": [64, 64]}, {"net_arch": {"pi": [32], "vf": [16, 8]}}, {"net_arch": []}):
        policy = ActorCriticPolicy(env.observation_space, env.action_space, lambda _: 0.0, **kwargs)
        actual = sum(p.numel() for p in policy.state_dict().values())
        assert policy_parameter_count(env.observation_space, env.action_space, {"policy_kwargs": kwargs}) == actual
    for full_std in (True, False):
        policy = ActorCriticPolicy(
            env.observation_space, env.action_space, lambda _: 0.0, use_sde=True, full_std=full_std, net_arch=[64]
        )
        actual = sum(p.numel() for p in policy.state_dict().values())
        entry = {"use_sde": True, "policy_kwargs": {"net_arch": [64], "full_std": full_std}}
        assert policy_parameter_count(env.observation_space, env.action_space, entry) >= actual


def test_an_intact_bundle_still_loads_and_resumes(run):
    agent = load_agent(run)
    agent.predict(np.zeros(31, dtype=np.float32))
    resumed = train(ENV, timesteps=96, resume=run, progress=False)
    assert resumed.num_timesteps >= 96


def test_the_refusal_messages_name_the_file(run):
    (run / "model.json").write_text("[" * 1000)
    message = _refused_by_load_agent(run, "nests deeper")
    assert str(run / "model.json") in message


def test_plain_json_check_does_not_recurse():
    from rough_terrain_gym.agents.artifacts import check_plain_json

    deep = current = {}
    for _ in range(10_000):
        current["a"] = {}
        current = current["a"]
    with pytest.raises(ValueError, match="nests deeper"):
        check_plain_json(deep, "x")
    check_plain_json({"a": [1, 2.5, "x", None, True, {"b": []}]}, "x")
