"""The one rule for numeric and boolean settings, shared by both envs and their terrains."""

import math
from fractions import Fraction

import numpy as np
import pytest

from rough_terrain_gym.envs.params import checked_number, flag_setting


def test_checked_number_takes_numpy_numbers_and_refuses_bools_nan_and_strings():
    helper = checked_number
    assert helper("n", np.float32(0.5), 0, 1) == 0.5 and type(helper("n", np.float32(0.5), 0, 1)) is float
    assert (
        helper("n", np.int64(5), 0, 9, integer=True) == 5 and type(helper("n", np.int64(5), 0, 9, integer=True)) is int
    )
    assert helper("n", Fraction(1, 2), 0, 1) == 0.5
    for bad, kwargs in [
        (True, {}),
        (np.bool_(False), {}),
        (math.nan, {}),
        (Fraction(10**400), {}),
        (5.0, {"integer": True}),
        (0.0, {"lo_open": True}),
        (1.0, {"hi_open": True}),
        ("0.5", {}),
    ]:
        with pytest.raises(ValueError, match="^n must") as err:
            helper("n", bad, 0, 1, **kwargs)
        assert "np." not in str(err.value)
    with pytest.raises(ValueError, match=r"n must lie in \[0, 5000\] m, got 20000000.0$"):
        helper("n", np.float64(2e7), 0, 5000, unit="m")


def test_flag_setting_takes_bools_only():
    assert flag_setting("f", np.bool_(True)) is True and flag_setting("f", False) is False
    for bad in ("no", 0, 1, None, np.int64(1)):
        with pytest.raises(ValueError, match="^f must be True or False"):
            flag_setting("f", bad)


@pytest.mark.parametrize("loader", ["vehicle", "rover"])
def test_parameter_files_that_are_not_small_yaml_text_are_refused_by_name(tmp_path, loader):
    from rough_terrain_gym.envs.srr.rover import RoverParams
    from rough_terrain_gym.envs.traverse.vehicle import VehicleParams

    load = VehicleParams.load if loader == "vehicle" else RoverParams.from_yaml
    huge = tmp_path / "huge.yml"
    with huge.open("wb") as handle:
        handle.truncate(40 * 2**30)  # sparse: read whole, this was a MemoryError
    latin = tmp_path / "latin.yml"
    latin.write_bytes("mu: 0.7 # café".encode("latin-1"))
    broken = tmp_path / "broken.yml"
    broken.write_text("mu: [0.7\n")
    cases = {huge: "bytes; at most", tmp_path: "not a regular file", latin: "not UTF-8", broken: "not valid YAML"}
    for path, message in cases.items():
        with pytest.raises(ValueError, match=message):
            load(path)
