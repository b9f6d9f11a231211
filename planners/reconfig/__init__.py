"""The thesis's stability-based pose optimizer for the SRR (§2.5, eq 11/12, Appendix B).

The performance index is

    Phi(theta) = sum_j K_j / g(gamma_j / gamma'_j) + sum_i K_{n+i} (theta_i - theta'_i)^2

with gamma_j the force–angle stability angle of tipover axis j, gamma'_j its value in the
nominal pose on level ground (Appendix B divides by ``theta_k_nom`` so that the weights
compare like with like; its hard-coded values are not its nominal pose's angles, and
``normalization="appendix_b"`` uses them instead), and theta' the nominal joints
(:mod:`envs.srr.index`).

The model is local (§2.2). It knows only what the rover senses: roll, pitch, differential,
joints and contact angles. The SRR is externally reconfigurable: moving a shoulder slides its
wheels along the ground and turns the body, so each wheel is held touching the plane through
its contact normal to its contact direction (the local terrain the contact angle describes),
its rim a disk in the body's wheel plane, and the body's height, roll, pitch and differential
follow the joints through those four contact constraints, to first order:
``u = u0 + S (theta - theta0)`` with ``S`` from the constraint Jacobians at the measured pose.
Against a full re-settle, its Phi is within 1 % after the hillside's 15 deg levelling move (the
uphill shoulder opened 15 deg, the downhill one closed 15 deg), and after the optimizer's own
moves on held-out rough terrain (up to the env's 10 deg a step) within 0.35 % at the median and
2.3 % for nine poses in ten; 15 deg moves in general are not within 1 %: where the ground
curves under the wheels, or the body rolls on it (the contact normals' part along the axles is
what no contact angle senses), the first-order model errs by tens of percent
(``tests/planners/test_reconfig_reference.py``). Holding the attitude fixed
instead, as Appendix B's sample code does with its level-body constants, misjudges a
hillside: opening the uphill shoulder would only lift those wheels, not level the body. The
candidate joints are boxed to small changes from the current ones as well as to the joint
limits.

The box-constrained minimum is found by a projected Polak–Ribière conjugate-gradient method,
preconditioned by the Gauss–Newton Hessian of Phi, ``sum_j Phi''(gamma_j) J_j J_j^T + 2 diag(K)``
with J the stability angles' Jacobian (Nocedal and Wright, Algorithm 5.3, with the
preconditioner refreshed at each point): its first step is a Gauss–Newton step, and the
conjugacy makes up for the curvature the Gauss–Newton model leaves out. Each trial step starts
at the minimum of that model along the search direction, with Armijo backtracking behind it.
Appendix B's ``dfunc`` differentiates by finite differences of the whole model; here the
geometry's derivatives are analytic and only the stability angles are differenced, along the
geometry's tangents.

Poses are optimized side by side, one to each of ``LANES`` lanes, and every loop over the
lanes is straight-line code that LLVM compiles to vector instructions: four poses an
instruction on AVX2. A pose that converges hands its lane to the next. A single call is a
batch of one, so both go through the same code.

The package, along those ideas:

* ``layout``: the flat arrays the kernels share, each laid out by one table of named fields;
* ``local_model``: the first-order contact model of one measured pose;
* ``evaluator``: Phi, its gradient and the stability angles' Jacobian over the lanes;
* ``cg``: one projected, preconditioned CG step of every lane;
* ``optimizer``: the batch driver that keeps the lanes full, and :class:`PoseOptimizer`.
"""

from rough_terrain_gym.envs.srr.rover import MODES
from rough_terrain_gym.planners.reconfig.layout import LANES
from rough_terrain_gym.planners.reconfig.optimizer import PoseOptimizer

__all__ = ["LANES", "MODES", "PoseOptimizer"]
