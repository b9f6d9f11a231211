"""The CG pose optimizer: its optimum, its gradient, its batches and its flat layouts (its Phi
and local model against a plain NumPy reference: ``test_reconfig_reference.py``)."""

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import minimize

from rough_terrain_gym.agents.bench import measured_poses
from rough_terrain_gym.envs.srr import RoverParams, scenario, settle_on_terrain
from rough_terrain_gym.planners.reconfig import PoseOptimizer

TOL_JOINT = 1e-4
"""rad: CG and scipy's L-BFGS-B agree on every joint of the optimum within this."""
TOL_PHI = 1e-9
"""CG's Phi is no more than this above scipy's."""


@pytest.fixture(scope="module")
def setup():
    params = RoverParams.from_yaml()
    step = gym.make("rough_terrain_gym:SRRReconfig-v0").unwrapped.max_step
    return params, step, measured_poses(60, seed=3), np.array([0.0, 0.0, -params.weight])


@pytest.mark.parametrize("mode", ["both", "shoulders", "arm"])
def test_cg_finds_scipys_optimum(setup, mode):
    params, step, data, force = setup
    opt = PoseOptimizer(params, mode, max_step=step)
    for k in range(0, 60, 3):
        args = [data[n][k] for n in ("joints", "roll", "pitch", "delta", "contact_angles")]
        x, phi = opt.optimize(*args, force)
        model = opt.local_model(*args, force)
        lo, hi = opt.bounds(args[0])
        ref = minimize(
            lambda z, m=model: opt.index(m, z),
            args[0],
            jac=lambda z, m=model: opt.gradient(m, z),
            method="L-BFGS-B",
            bounds=list(zip(lo, hi)),
            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 2000},
        )
        assert phi <= ref.fun + TOL_PHI
        np.testing.assert_allclose(x, ref.x, atol=TOL_JOINT)
        assert np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12)
        frozen = [i for i in range(5) if i not in opt.active]
        np.testing.assert_array_equal(x[frozen], args[0][frozen])


def test_gradient_matches_central_differences(setup):
    params, step, data, force = setup
    opt = PoseOptimizer(params, "both", max_step=step)
    for k in range(0, 60, 6):
        args = [data[n][k] for n in ("joints", "roll", "pitch", "delta", "contact_angles")]
        model = opt.local_model(*args, force)
        x = args[0] + np.radians([3.0, -2.0, 5.0, 4.0, -3.0])
        h = 1e-6
        fd = np.array([(opt.index(model, x + h * e) - opt.index(model, x - h * e)) / (2 * h) for e in np.eye(5)])
        np.testing.assert_allclose(opt.gradient(model, x), fd, rtol=1e-5, atol=1e-5)


def test_appendix_b_normalization_runs_eq_12_with_its_constants():
    """The optimizer's index with ``normalization="appendix_b"`` against eq 12 written out with
    Appendix B's hard-coded divisors, at the measured pose's own joints (the local model is
    exact there), and the optimizers of the two settings differ."""
    from rough_terrain_gym.envs.srr.rover import APPENDIX_B_NORMALIZING_DEG
    from rough_terrain_gym.envs.srr.stability import force_angle_stability

    params = RoverParams.from_yaml()
    pose = settle_on_terrain(params, scenario("hillside"), 5.0, 0.0, 0.0, params.joint_nominal)
    force = np.array([0.0, 0.0, -params.weight])
    gamma = force_angle_stability(pose.contacts, pose.com, force)
    opt = PoseOptimizer(params, "both", normalization="appendix_b")
    model = opt.local_model(params.joint_nominal, pose.roll, pose.pitch, pose.delta, pose.contact_angles, force)
    expected = float(np.sum(np.radians(APPENDIX_B_NORMALIZING_DEG) / gamma))
    assert opt.index(model, params.joint_nominal) == pytest.approx(expected, rel=1e-6)
    default = PoseOptimizer(params, "both")
    assert default.index(model, params.joint_nominal) != pytest.approx(expected, rel=0.05)
    with pytest.raises(ValueError, match="normalization"):
        PoseOptimizer(params, "both", normalization="thesis")


def test_bad_mode_and_step_raise():
    params = RoverParams.from_yaml()
    with pytest.raises(ValueError, match="mode"):
        PoseOptimizer(params, "legs")
    with pytest.raises(ValueError, match="max_step"):
        PoseOptimizer(params, "both", max_step=np.ones(3))


@pytest.mark.parametrize("mode", ["both", "shoulders", "arm"])
def test_batch_agrees_with_one_pose_at_a_time(setup, mode):
    """More poses than lanes, so lanes are refilled as poses converge and emptied at the end."""
    from rough_terrain_gym.planners.reconfig import LANES

    params, step, _data, force = setup
    data = measured_poses(LANES + 77, seed=5)
    opt = PoseOptimizer(params, mode, max_step=step)
    args = [data[n] for n in ("joints", "roll", "pitch", "delta", "contact_angles")]
    joints, phis, iterations = opt.optimize_batch(*args, force, return_iterations=True)
    assert joints.shape == (LANES + 77, 5) and phis.shape == (LANES + 77,)
    for k in range(0, LANES + 77, 7):
        x, phi = opt.optimize(*[a[k] for a in args], force)
        np.testing.assert_allclose(joints[k], x, rtol=0, atol=1e-12)
        assert phis[k] == pytest.approx(phi, rel=1e-12)
    assert np.all(iterations >= 1) and np.median(iterations) < 20


def test_empty_batch(setup):
    params, step, _data, force = setup
    opt = PoseOptimizer(params, "both", max_step=step)
    joints, phis = opt.optimize_batch(np.empty((0, 5)), np.empty(0), np.empty(0), np.empty(0), np.empty((0, 4)), force)
    assert joints.shape == (0, 5) and phis.shape == (0,)


def test_bad_batch_input_raises(setup):
    params, step, data, force = setup
    opt = PoseOptimizer(params, "both", max_step=step)
    args = [data[n][:4] for n in ("joints", "roll", "pitch", "delta", "contact_angles")]
    with pytest.raises(ValueError, match="roll must have shape"):
        opt.optimize_batch(args[0], args[1][:3], *args[2:], force)
    with pytest.raises(ValueError, match="contact_angles must have shape"):
        opt.optimize_batch(*args[:4], args[4][:, :3], force)
    bad = args[0].copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="joints must be finite"):
        opt.optimize_batch(bad, *args[1:], force)
    with pytest.raises(ValueError, match="force"):
        opt.optimize_batch(*args, np.array([0.0, np.inf, -1.0]))
    with pytest.raises(ValueError, match="joints must have shape"):
        opt.optimize(np.zeros(4), 0.0, 0.0, 0.0, np.zeros(4), force)


def test_layout_constants_are_their_tables_offsets():
    """Every field of every layout table is exported under its prefix, at the offset the table
    gives it: a constant keyed to the wrong field would read another field's rows."""
    from rough_terrain_gym.planners.reconfig import layout

    for prefix, fields in layout.LAYOUTS.items():
        offsets = layout.field_offsets(fields)
        for name, offset in offsets.items():
            assert getattr(layout, f"{prefix}_{name}") == offset, f"{prefix}_{name}"
        exported = {n for n in vars(layout) if n.startswith(f"{prefix}_") and isinstance(getattr(layout, n), int)}
        assert exported == {f"{prefix}_{name}" for name in offsets}
    # The CG copies the evaluator's results as one block, rows R_B2 to the end of the scratch.
    assert layout.R_B2 < layout.R_PHI < layout.R_GRAD < layout.R_JAC < layout.R_SIZE
    assert layout.S_SIZE - layout.S_EVALUATED == layout.R_SIZE - layout.R_B2
    assert layout.R_WHEEL + 4 * layout.W_SIZE == layout.R_COM
    assert layout.ROW == layout.LANES + 4


def test_field_offsets_refuses_a_bad_table():
    from rough_terrain_gym.planners.reconfig.layout import field_offsets

    assert field_offsets((("A", 2), ("B", 3))) == {"A": 0, "B": 2, "SIZE": 5}
    with pytest.raises(ValueError, match="'A'"):
        field_offsets((("A", 2), ("A", 3)))
    with pytest.raises(ValueError, match="'SIZE'"):
        field_offsets((("SIZE", 1),))
    with pytest.raises(ValueError, match="size 0"):
        field_offsets((("A", 0),))
