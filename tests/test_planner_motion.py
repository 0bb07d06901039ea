"""Eq. (3) has one implementation: geometry.motion, on floats and duals, used by filter and planner."""

import numpy as np

from binsim_loop import dual
from binsim_loop.estimation import ukf
from binsim_loop.geometry import motion, rotation
from binsim_loop.planning.rewards import motion_maps, time_update

# Exact maps evaluated two ways in double precision on O(1) numbers: rounding only.
ATOL = 1e-13
# Central differences with H = 1e-6 on O(1) smooth maps: truncation ~1e-12, rounding ~1e-10.
H, FD_ATOL = 1e-6, 1e-8


def test_motion_by_hand():
    # turning right by 90°: a source on the left (+y) ends up behind (-z)
    np.testing.assert_allclose(motion([1.0, 0.0], [0.0, 0.0, np.pi / 2]), [0.0, -1.0], atol=ATOL)
    # stepping 0.5 m forwards towards a source 1 m ahead halves its distance
    np.testing.assert_allclose(motion([0.0, 1.0], [0.0, 0.5, 0.0]), [0.0, 0.5], atol=ATOL)
    # a source in front, the head turns right by 30°: the source is now to its left (+y)
    y, z = motion([0.0, 2.0], [0.0, 0.0, np.deg2rad(30.0)])
    assert y > 0 and abs(np.hypot(y, z) - 2.0) < ATOL


def test_motion_is_the_filters_rigid_motion_and_equals_the_rotation_matrix():
    assert ukf.rigid_motion is motion
    rng = np.random.default_rng(3)
    x = rng.normal(size=(4, 2))
    u = rng.normal(size=3)
    np.testing.assert_allclose(motion(x, u), (rotation(u[2]).T @ (x - u[:2]).T).T, atol=ATOL)


def test_motion_on_duals_matches_finite_differences():
    rng = np.random.default_rng(4)
    xu = rng.normal(size=5)

    def f(v):
        return motion(v[..., :2], v[..., 2:])

    d = f(dual.seed(xu))
    np.testing.assert_allclose(d.value, f(xu), atol=ATOL)
    for i in range(5):
        e = np.zeros(5)
        e[i] = H
        np.testing.assert_allclose(d.deriv[:, i], (f(xu + e) - f(xu - e)) / (2 * H), atol=FD_ATOL)


def test_planner_time_update_is_motion_of_mean_and_covariance():
    """The planner's closed-form 5 × 5 step equals eq. (3) on the mean and, for P ↦ RᵀPR,
    eq. (3) with T = 0 applied to P's rows (giving P R) and then to the rows of its
    transpose (Rᵀ P R)."""
    rng = np.random.default_rng(5)
    controls = np.column_stack([rng.uniform(-0.1, 0.1, (6, 2)), rng.uniform(-0.3, 0.3, 6)])
    maps, shifts = motion_maps(controls, np)
    for step, u in enumerate(controls):
        a = rng.normal(size=(2, 2))
        cov, mean = a @ a.T + 0.1 * np.eye(2), rng.normal(size=2)
        state = np.array([[mean[0], mean[1], cov[0, 0], cov[1, 0], cov[1, 1]]])
        new = time_update(state, maps[step], shifts[step])[0]
        turn = np.array([0.0, 0.0, u[2]])
        rotated = motion(motion(cov, turn).T, turn)
        np.testing.assert_allclose(new[:2], motion(mean, u), atol=ATOL)
        np.testing.assert_allclose(
            new[2:], [rotated[0, 0], rotated[1, 0], rotated[1, 1]], atol=ATOL
        )
