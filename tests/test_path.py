"""Tests for reftraj.planning.path: the piecewise-linear joint-space Path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reftraj.errors import ConfigError
from reftraj.planning.path import Path

TOL = 1e-12  # exact arithmetic up to rounding


@pytest.fixture
def l_path() -> Path:
    """(0,0) -> (3,4) -> (3,0): lengths 5 and 4."""
    return Path(np.array([[0.0, 0.0], [3.0, 4.0], [3.0, 0.0]]))


@pytest.fixture
def random_path() -> Path:
    rng = np.random.default_rng(11)
    return Path(np.cumsum(rng.normal(0.0, 0.4, size=(12, 6)), axis=0))


# ---------------------------------------------------------------------------- construction


@pytest.mark.parametrize(
    ("waypoints", "match"),
    [
        (np.zeros((1, 6)), "at least 2 waypoints"),
        (np.zeros((0, 6)), "at least 2 waypoints"),
        (np.zeros(6), r"shape \(N, nq\)"),
        (np.zeros((2, 0)), r"shape \(N, nq\)"),
        (np.zeros((2, 3, 1)), r"shape \(N, nq\)"),
        ([[0.0, 1.0], [math.nan, 0.0]], "NaN"),
        ([[0.0, 1.0], [math.inf, 0.0]], "NaN or infinite"),
    ],
)
def test_bad_waypoints(waypoints: object, match: str) -> None:
    with pytest.raises(ConfigError, match=match) as err:
        Path(waypoints)  # type: ignore[arg-type]
    assert err.value.input == "waypoints"


def test_waypoints_are_copied_and_read_only() -> None:
    wp = np.array([[0.0, 0.0], [1.0, 1.0]])
    p = Path(wp)
    wp[0, 0] = 5.0
    assert p.waypoints[0, 0] == 0.0
    with pytest.raises(ValueError):
        p.waypoints[0, 0] = 1.0
    assert len(p) == 2 and p.nq == 2
    np.testing.assert_array_equal(p.start, [0.0, 0.0])
    np.testing.assert_array_equal(p.end, [1.0, 1.0])


# ----------------------------------------------------------------------------------- lengths


def test_lengths(l_path: Path) -> None:
    np.testing.assert_allclose(l_path.segment_lengths(), [5.0, 4.0], atol=TOL)
    assert l_path.length() == pytest.approx(9.0, abs=TOL)
    np.testing.assert_allclose(l_path.cumulative_length(), [0.0, 5.0, 9.0], atol=TOL)


def test_time_bound(l_path: Path) -> None:
    # segment 1: |dq| = (3, 4) at v = (1, 2) -> max(3, 2) = 3; segment 2: (0, 4) -> 2
    assert l_path.time_bound([1.0, 2.0]) == pytest.approx(5.0, abs=TOL)
    for bad in ([1.0, 0.0], [1.0, -1.0], [1.0, 2.0, 3.0]):
        with pytest.raises(ConfigError, match="velocity"):
            l_path.time_bound(bad)


def test_time_bound_of_a_straight_path_matches_the_task_bound() -> None:
    from reftraj.tasks import velocity_time_bound

    q0, q1 = np.zeros(3), np.array([1.0, -2.0, 0.5])
    v = np.array([1.0, 3.0, 0.2])
    straight = Path(np.linspace(q0, q1, 7))
    assert straight.time_bound(v) == pytest.approx(velocity_time_bound(q0, q1, v), rel=1e-12)


# ---------------------------------------------------------------------------------- sampling


def test_interpolate(l_path: Path) -> None:
    np.testing.assert_allclose(l_path.interpolate(0.0), [0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(l_path.interpolate(2.5), [1.5, 2.0], atol=TOL)
    np.testing.assert_allclose(l_path.interpolate(5.0), [3.0, 4.0], atol=TOL)
    np.testing.assert_allclose(l_path.interpolate(7.0), [3.0, 2.0], atol=TOL)
    np.testing.assert_allclose(l_path.interpolate(9.0), [3.0, 0.0], atol=TOL)
    # clipped beyond the ends
    np.testing.assert_allclose(l_path.interpolate(-1.0), [0.0, 0.0], atol=TOL)
    np.testing.assert_allclose(l_path.interpolate(100.0), [3.0, 0.0], atol=TOL)
    # shapes
    assert l_path.interpolate(1.0).shape == (2,)
    out = l_path.interpolate([0.0, 2.5, 9.0])
    assert out.shape == (3, 2)
    np.testing.assert_allclose(out[1], [1.5, 2.0], atol=TOL)


def test_interpolate_hits_waypoints_and_stays_on_the_path(random_path: Path) -> None:
    cum = random_path.cumulative_length()
    np.testing.assert_allclose(random_path.interpolate(cum), random_path.waypoints, atol=1e-12)
    s = np.linspace(0.0, random_path.length(), 301)
    pts = random_path.interpolate(s)
    np.testing.assert_allclose(random_path.distance(pts), 0.0, atol=1e-9)
    # arc length is preserved: consecutive points are as far apart as their s values
    # (or less, where they straddle a corner)
    gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert np.all(gaps <= np.diff(s) + 1e-12)


def test_interpolate_with_repeated_waypoint() -> None:
    p = Path(np.array([[0.0], [1.0], [1.0], [3.0]]))
    np.testing.assert_allclose(p.interpolate([0.5, 1.0, 2.0, 3.0]).ravel(), [0.5, 1.0, 2.0, 3.0])
    assert np.all(np.isfinite(p.distance(np.array([[1.0], [2.5]]))))


def test_resample(random_path: Path) -> None:
    for step in (0.05, 0.13, 1.0, 10.0):
        r = random_path.resample(step)
        gaps = np.linalg.norm(np.diff(r.waypoints, axis=0), axis=1)
        assert gaps.max() <= step + 1e-12
        assert gaps.min() > 0.0
        np.testing.assert_array_equal(r.start, random_path.start)
        np.testing.assert_allclose(r.end, random_path.end, atol=1e-12)
        assert r.length() == pytest.approx(random_path.length(), rel=1e-12)
        # every original waypoint is kept, in order
        k = 0
        for w in random_path.waypoints:
            while k < len(r) and not np.allclose(r.waypoints[k], w, atol=1e-12):
                k += 1
            assert k < len(r), "original waypoint missing"
        # and nothing leaves the original polyline
        np.testing.assert_allclose(random_path.distance(r.waypoints), 0.0, atol=1e-9)


def test_resample_counts(l_path: Path) -> None:
    r = l_path.resample(1.0)  # 5 + 4 equal parts
    assert len(r) == 10
    r = l_path.resample(2.0)  # ceil(5/2) = 3 parts of 5/3, 2 parts of 2
    assert len(r) == 6
    np.testing.assert_allclose(r.waypoints[3], [3.0, 4.0], atol=TOL)


@pytest.mark.parametrize("step", [0.0, -1.0, math.nan, math.inf])
def test_resample_bad_step(l_path: Path, step: float) -> None:
    with pytest.raises(ConfigError, match="step"):
        l_path.resample(step)


# ---------------------------------------------------------------------------- nearest, dist


def test_nearest_index_and_vertex_distance_vs_brute_force(random_path: Path) -> None:
    rng = np.random.default_rng(12)
    wp = random_path.waypoints
    qs = wp[rng.integers(0, len(wp), 200)] + rng.normal(0.0, 0.5, (200, 6))
    brute = np.linalg.norm(qs[:, None, :] - wp[None], axis=2)
    idx = random_path.nearest_index(qs)
    np.testing.assert_array_equal(idx, np.argmin(brute, axis=1))
    np.testing.assert_allclose(random_path.vertex_distance(qs), brute.min(axis=1), atol=1e-9)
    # one configuration -> scalars
    k = random_path.nearest_index(qs[0])
    assert isinstance(k, int) and k == int(np.argmin(brute[0]))
    d = random_path.vertex_distance(qs[0])
    assert isinstance(d, float) and d == pytest.approx(brute[0].min(), abs=1e-9)
    # a waypoint itself is at distance 0 (up to the rounding of the expanded square)
    assert random_path.nearest_index(wp[4]) == 4
    assert random_path.vertex_distance(wp[4]) == pytest.approx(0.0, abs=1e-6)


def test_distance_vs_dense_sampling(random_path: Path) -> None:
    """Sampling the polyline every h gives an upper bound on the exact distance that is at
    most h/2 too large (the nearest point is within h/2 of a sample)."""
    h = 1e-3
    dense = random_path.resample(h).waypoints
    rng = np.random.default_rng(13)
    qs = random_path.interpolate(rng.uniform(0, random_path.length(), 100))
    qs = qs + rng.normal(0.0, 0.3, qs.shape)
    exact = random_path.distance(qs)
    sampled = np.linalg.norm(qs[:, None, :] - dense[None], axis=2).min(axis=1)
    assert np.all(exact <= sampled + 1e-12)
    assert np.all(sampled - exact <= h / 2 + 1e-12)
    assert isinstance(random_path.distance(qs[0]), float)


def test_distance_exact_values(l_path: Path) -> None:
    np.testing.assert_allclose(
        l_path.distance(np.array([[0.0, 0.0], [4.0, 2.0], [3.0, -1.0], [-3.0, -4.0]])),
        [0.0, 1.0, 1.0, 5.0],
        atol=TOL,
    )
    # the vertex distance is larger away from vertices
    assert l_path.vertex_distance([4.0, 2.0]) == pytest.approx(math.sqrt(5.0))


@pytest.mark.parametrize("bad", [np.zeros(3), np.zeros((4, 3)), np.zeros((2, 2, 2))])
def test_bad_query_shapes(l_path: Path, bad: np.ndarray) -> None:
    for call in (l_path.nearest_index, l_path.vertex_distance, l_path.distance):
        with pytest.raises(ConfigError, match="q must have shape"):
            call(bad)


# --------------------------------------------------------------------------------- combining


def test_reversed(random_path: Path) -> None:
    r = random_path.reversed()
    np.testing.assert_array_equal(r.waypoints, random_path.waypoints[::-1])
    assert r.length() == pytest.approx(random_path.length(), rel=1e-12)
    np.testing.assert_array_equal(r.reversed().waypoints, random_path.waypoints)


def test_concatenate(l_path: Path) -> None:
    tail = Path(np.array([[3.0, 0.0], [0.0, 0.0]]))
    joined = l_path.concatenate(tail)
    np.testing.assert_array_equal(joined.waypoints, [[0, 0], [3, 4], [3, 0], [0, 0]])
    assert joined.length() == pytest.approx(12.0)
    near = Path(np.array([[3.0, 1e-10], [0.0, 0.0]]))
    assert len(l_path.concatenate(near)) == 4  # within the default tol
    gap = Path(np.array([[3.0, 0.1], [0.0, 0.0]]))
    with pytest.raises(ConfigError, match=r"path 1 starts 0\.1 rad away") as err:
        l_path.concatenate(gap)
    assert err.value.value == pytest.approx(0.1)
    assert len(l_path.concatenate(gap, tol=0.2)) == 4


def test_join(l_path: Path) -> None:
    a = Path(np.array([[3.0, 0.0], [0.0, 0.0]]))
    b = Path(np.array([[0.0, 0.0], [0.0, 1.0]]))
    joined = Path.join([l_path, a, b])
    assert len(joined) == 5
    assert joined.length() == pytest.approx(13.0)
    assert Path.join([l_path]).length() == pytest.approx(9.0)
    with pytest.raises(ConfigError, match="at least one path"):
        Path.join([])
    with pytest.raises(ConfigError, match="path 1 has 3 joints, expected 2"):
        Path.join([l_path, Path(np.zeros((2, 3)))])
    with pytest.raises(ConfigError, match="path 2 starts"):
        Path.join([l_path, a, Path(np.array([[1.0, 1.0], [2.0, 2.0]]))])
