"""Tests of imunoise.geo.earth: reference tables, independent geometry (the meridian ellipse in
its parametric form, gradient normals, finite differences), round trips and an exact closed-form
normal gravity field."""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
import pytest

from imunoise.constants import DEG, OMEGA_EARTH, WGS84_A, WGS84_F, WGS84_GAMMA_E, WGS84_GM
from imunoise.errors import InputError
from imunoise.geo import earth, kernels

A = WGS84_A
B = A * (1.0 - WGS84_F)
EPS = float(np.finfo(np.float64).eps)
#: Published WGS84 normal gravity at the poles, m/s² (NIMA TR8350.2 table 3.4).
GAMMA_POLE = 9.8321849378

LATS_DEG = [-90.0, -89.9999, -89.0, -60.0, -45.0, -10.0, -1e-7, 0.0, 1e-7, 10.0, 33.3, 45.0,
            60.0, 80.0, 89.0, 89.9999, 90.0]
HEIGHTS = [-1e4, -100.0, 0.0, 1.0, 1e3, 1e4, 1e5, 1e6, 1e7]
LONS = [-math.pi, -2.0, -0.3, 0.0, 0.7, 2.5, math.pi]


def grid() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    la, lo, hh = np.meshgrid(np.deg2rad(LATS_DEG), LONS, HEIGHTS, indexing="ij")
    return la, lo, hh


def wrap(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def ellipse_point(beta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Meridian-ellipse point (a cos β, b sin β) of parametric latitude β and the geodetic
    latitude of its gradient normal (x/a², z/b²): geometry independent of eqs. 182-187."""
    x0, z0 = A * np.cos(beta), B * np.sin(beta)
    return x0, z0, np.arctan2(z0 / B**2, x0 / A**2)


# --------------------------------------------------------------------------- LLA → ECEF tables

LLA_XYZ = [  # (lat deg, lon deg, h m) → ECEF m: closed forms at the equator / poles
    ((0.0, 0.0, 0.0), (A, 0.0, 0.0)),
    ((0.0, 0.0, 1234.5), (A + 1234.5, 0.0, 0.0)),
    ((0.0, 90.0, -1.0), (0.0, A - 1.0, 0.0)),
    ((0.0, 180.0, 1e7), (-(A + 1e7), 0.0, 0.0)),
    ((0.0, -90.0, -1e4), (0.0, -(A - 1e4), 0.0)),
    ((90.0, 0.0, 0.0), (0.0, 0.0, B)),
    ((90.0, 37.0, 250.0), (0.0, 0.0, B + 250.0)),
    ((-90.0, 0.0, -1.0), (0.0, 0.0, -(B - 1.0))),
    # published: pymap3d's test point (scivision/pymap3d tests/test_geodetic.py), 1e-5 m digits
    ((42.0, -82.0, 200.0), (660675.2518247, -4700948.68316, 4245737.66222)),
]


@pytest.mark.parametrize(("lla", "xyz"), LLA_XYZ)
def test_lla_to_ecef_reference(lla: tuple[float, float, float],
                               xyz: tuple[float, float, float]) -> None:
    r = earth.lla_to_ecef(lla[0] * DEG, lla[1] * DEG, lla[2])
    # cos(π/2) = 6e-17 in float64 leaves ~4e-10 m off-axis; the published point has 1e-5 m digits
    assert np.allclose(r, xyz, rtol=0.0, atol=1e-5 if lla[0] == 42.0 else 1e-8)


@pytest.mark.parametrize(("lla", "xyz"), LLA_XYZ)
@pytest.mark.parametrize("method", earth.ECEF_TO_LLA_METHODS)
def test_ecef_to_lla_reference(lla: tuple[float, float, float], xyz: tuple[float, float, float],
                               method: str) -> None:
    out = earth.ecef_to_lla(np.array(xyz), method=method)
    # 1e-5 m digits of the published point → 1e-5/6.4e6 rad; else a few ulp of |r|
    tol_h = 2e-5 if lla[0] == 42.0 else 8 * EPS * float(np.linalg.norm(xyz))
    tol_ang = 3e-12 if lla[0] == 42.0 else 1e-15
    assert abs(out[0] - lla[0] * DEG) <= tol_ang
    assert abs(out[2] - lla[2]) <= tol_h
    if abs(lla[0]) < 90.0:  # the longitude of a pole is undefined (0 is returned)
        assert abs(wrap(out[1] - lla[1] * DEG)) <= tol_ang
    else:
        assert out[1] == 0.0


def test_lla_to_ecef_matches_parametric_ellipse() -> None:
    la, lo, hh = grid()
    beta = np.arctan2(B * np.sin(la), A * np.cos(la))  # tan β = (b/a) tan lat
    xi = A * np.cos(beta) + hh * np.cos(la)
    ref = np.stack([xi * np.cos(lo), xi * np.sin(lo), B * np.sin(beta) + hh * np.sin(la)], -1)
    r = earth.lla_to_ecef(la, lo, hh)
    # both sides round a handful of O(|r|) terms: a few ulp of |r|
    assert np.all(np.linalg.norm(r - ref, axis=-1) <= 8 * EPS * np.linalg.norm(ref, axis=-1))


# --------------------------------------------------------------------------- ECEF → LLA

def test_round_trip_iterative() -> None:
    la, lo, hh = grid()
    r = earth.lla_to_ecef(la, lo, hh)
    out = earth.ecef_to_lla(r)
    # measured max 3.3e-16 rad; the brief's 1e-14 rad
    assert np.max(np.abs(out[..., 0] - la)) <= 1e-14
    off_pole = np.abs(la) < math.pi / 2
    assert np.max(np.abs(wrap(out[..., 1] - lo))[off_pole]) <= 1e-14
    # h: 1e-9 m is ~1 ulp of the coordinates themselves (ulp(6.4e6 m) = 9.3e-10 m), so the bound
    # is rounding-level: lla_to_ecef rounds each coordinate (≤ ~2 eps|r| over its few steps) and
    # the projection h = ξ cos + z sin − a√(..) adds ~3 eps|r|; measured max 2.9 eps|r|.
    assert np.all(np.abs(out[..., 2] - hh) <= 8 * EPS * np.linalg.norm(r, axis=-1))


@pytest.mark.parametrize(("hmax", "lat_bound"), [
    # dense-grid maxima of Bowring's latitude error (measured: 1.41e-13, 1.47e-11, 2.34e-9,
    # 8.25e-9 rad, all near ±45°); bounds = 2× the maxima for off-grid points. 1.4e-13 rad is
    # 0.9 µm on the ground, 8.3e-9 rad at 10 000 km is 0.14 m.
    (1e4, 3e-13), (1e5, 3e-11), (1e6, 5e-9), (1e7, 1.7e-8)])
def test_bowring_accuracy(hmax: float, lat_bound: float) -> None:
    la = np.deg2rad(np.linspace(-90.0, 90.0, 3601))
    hh = np.array([-hmax, hmax])[:, None] if hmax <= 1e6 else np.array([-1e4, hmax])[:, None]
    r = earth.lla_to_ecef(la, 0.4, hh)
    out = earth.ecef_to_lla(r, method="bowring")
    assert np.max(np.abs(out[..., 0] - la)) <= lat_bound
    # h is the projection on the normal, stationary in lat: rounding-level as for "iterative"
    assert np.all(np.abs(out[..., 2] - hh) <= 8 * EPS * np.linalg.norm(r, axis=-1))


def test_ecef_round_trip_down_to_50_km_from_the_centre() -> None:
    rng = np.random.default_rng(11)
    d = rng.normal(size=(20000, 3))
    r = d / np.linalg.norm(d, axis=1, keepdims=True) * rng.uniform(5e4, 2e7, (20000, 1))
    lla = earth.ecef_to_lla(r)
    back = earth.lla_to_ecef(lla[:, 0], lla[:, 1], lla[:, 2])
    # rounding-level (ulp of the O(a) intermediate terms R_N, h): measured max 2.6e-9 m
    assert np.max(np.linalg.norm(back - r, axis=1)) <= 16 * EPS * A


@pytest.mark.parametrize("method", earth.ECEF_TO_LLA_METHODS)
def test_centre_region_is_finite(method: str) -> None:
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [4e4, 0.0, 1.0],
                    [1e3, 2e3, 1e3], [3e4, 1e3, 1e4], [-A / 2, 0.0, 0.0], [0.0, 0.0, B / 2]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no division by zero / invalid value warnings
        out = earth.ecef_to_lla(pts, method=method)
    assert np.all(np.isfinite(out))
    assert np.all(np.abs(out[:, 0]) <= math.pi / 2)
    assert out[0].tolist() == [0.0, 0.0, -A]
    # points on the axes: the equator or pole foot point (pymap3d's xyz2lla table)
    assert np.allclose(out[6], [0.0, math.pi, -A / 2], rtol=0, atol=1e-8)
    assert np.allclose(out[7], [math.pi / 2, 0.0, -B / 2], rtol=0, atol=1e-8)


# --------------------------------------------------------------------------- radii

def test_radii_match_the_digest_forms() -> None:
    la = np.deg2rad(np.linspace(-90, 90, 721))
    c, s = np.cos(la), np.sin(la)
    q = (A * c) ** 2 + (B * s) ** 2
    # eq. 187 written as (ab)²/((a cos)² + (b sin)²)^1.5, and R_N = a²/√q: different roundings
    assert np.allclose(earth.meridian_radius(la), (A * B) ** 2 / q**1.5, rtol=1e-14, atol=0)
    assert np.allclose(earth.prime_vertical_radius(la), A**2 / np.sqrt(q), rtol=1e-14, atol=0)


def test_prime_vertical_radius_is_normal_length_to_the_axis() -> None:
    beta = np.deg2rad(np.linspace(-89.9999, 89.9999, 501))
    x0, z0, lat = ellipse_point(beta)
    n = np.stack([x0 / A**2, z0 / B**2])
    n /= np.linalg.norm(n, axis=0)
    t = x0 / n[0]  # distance along the normal from the surface to the z-axis
    assert np.allclose(earth.prime_vertical_radius(lat), t, rtol=1e-13, atol=0)


def test_meridian_radius_is_arc_per_latitude() -> None:
    beta, db = np.deg2rad(np.linspace(-89.0, 89.0, 179)), 1e-5
    xp, zp, lp = ellipse_point(beta + db)
    xm, zm, lm = ellipse_point(beta - db)
    rm_fd = np.hypot(xp - xm, zp - zm) / (lp - lm)
    _, _, lat = ellipse_point(beta)
    # chord/Δlat − R_M = O(δ²) ≈ 1e-10 relative (δ ≈ 1e-5), rounding ≈ 1e-11: bound 1e-9
    assert np.allclose(earth.meridian_radius(lat), rm_fd, rtol=1e-9, atol=0)


# --------------------------------------------------------------------------- frames

def test_rotations_orthonormal_right_handed() -> None:
    la, lo, _ = grid()
    for C in (earth.rot_enu_to_ecef(la, lo), earth.rot_ned_to_ecef(la, lo)):
        assert C.shape == (*la.shape, 3, 3)
        CtC = np.swapaxes(C, -1, -2) @ C
        assert np.max(np.abs(CtC - np.eye(3))) <= 4 * EPS
        assert np.max(np.abs(np.linalg.det(C) - 1.0)) <= 4 * EPS


def test_enu_axes_are_finite_difference_directions() -> None:
    la = np.deg2rad(np.array([-89.99, -60.0, -10.0, 0.0, 33.3, 75.0, 89.99]))[:, None]
    lo, hh = np.array([[-2.0, 0.0, 1.1]]), 500.0
    C = earth.rot_enu_to_ecef(la, lo)
    # central chord on the latitude circle is exactly parallel to the tangent: large step
    east = earth.lla_to_ecef(la, lo + 0.1, hh) - earth.lla_to_ecef(la, lo - 0.1, hh)
    north = earth.lla_to_ecef(la + 1e-4, lo, hh) - earth.lla_to_ecef(la - 1e-4, lo, hh)
    r0 = earth.lla_to_ecef(la, lo, 0.0)
    up = r0 / np.array([A**2, A**2, B**2])  # gradient normal of the ellipsoid
    for k, v in enumerate((east, north, up)):
        v = v / np.linalg.norm(v, axis=-1, keepdims=True)
        # chord direction error O(δ² e²) ≈ 1e-10, rounding ≈ 1e-12: bound 1e-9
        assert np.max(np.abs(C[..., :, k] - v)) <= 1e-9
    ned = earth.rot_ned_to_ecef(la, lo)
    assert np.array_equal(ned, np.stack([C[..., 1], C[..., 0], -C[..., 2]], -1))


def test_local_frame_conversions() -> None:
    lat0, lon0, h0 = 44.5 * DEG, 11.3 * DEG, 60.0
    assert np.allclose(earth.lla_to_enu(lat0, lon0, h0 + 123.0, lat0, lon0, h0), [0, 0, 123.0],
                       rtol=0, atol=8 * EPS * A)  # straight up: closed form
    rng = np.random.default_rng(5)
    p = rng.uniform(-1e5, 1e5, (500, 3))
    lla = earth.enu_to_lla(p, lat0, lon0, h0)
    back = earth.lla_to_enu(lla[:, 0], lla[:, 1], lla[:, 2], lat0, lon0, h0)
    assert np.max(np.abs(back - p)) <= 16 * EPS * A  # rounding of O(a) coordinates
    ned = earth.lla_to_ned(lla[:, 0], lla[:, 1], lla[:, 2], lat0, lon0, h0)
    assert np.allclose(ned, np.stack([p[:, 1], p[:, 0], -p[:, 2]], -1), rtol=0, atol=16 * EPS * A)
    assert np.allclose(earth.ned_to_lla(ned, lat0, lon0, h0), lla, rtol=0, atol=1e-8)
    r = earth.enu_to_ecef(p, lat0, lon0, h0)
    assert np.allclose(earth.ecef_to_enu(r, lat0, lon0, h0), p, rtol=0, atol=16 * EPS * A)
    assert np.allclose(earth.ned_to_ecef(earth.ecef_to_ned(r, lat0, lon0, h0), lat0, lon0, h0),
                       r, rtol=0, atol=16 * EPS * A)
    # one point seen from many origins broadcasts
    many = earth.ecef_to_enu(r[0], np.array([lat0, -lat0]), lon0, h0)
    assert many.shape == (2, 3)


# --------------------------------------------------------------------------- gravity

def exact_normal_gravity(r: np.ndarray) -> np.ndarray:
    """Gradient of the closed-form normal potential (Heiskanen & Moritz 1967 eqs. 2-126, 6-8)
    in ellipsoidal coordinates (u, β), by complex step: an independent, exact field."""
    lin = math.sqrt(A * A - B * B)

    def q(u: Any) -> Any:
        return 0.5 * ((1 + 3 * u * u / lin**2) * np.arctan(lin / u) - 3 * u / lin)

    def potential(p: np.ndarray) -> Any:
        rho2, z2 = p[0] ** 2 + p[1] ** 2, p[2] ** 2
        t = rho2 + z2 - lin**2
        u2 = 0.5 * t * (1 + np.sqrt(1 + 4 * lin**2 * z2 / t**2))
        u = np.sqrt(u2)
        w2 = OMEGA_EARTH**2
        return (WGS84_GM / lin * np.arctan(lin / u) + 0.5 * w2 * A * A * q(u) / q(B)
                * (z2 / u2 - 1 / 3) + 0.5 * w2 * rho2)

    g = np.zeros(3)
    for i in range(3):
        p = r.astype(complex)
        p[i] += 1e-20j
        g[i] = potential(p).imag / 1e-20
    return g


def test_normal_gravity_published_values() -> None:
    assert earth.normal_gravity(0.0, 0.0) == WGS84_GAMMA_E  # (1 + k·0)/√1 exactly
    # γ_p published to 1e-10 m/s²; γ_e (also 10 digits) propagates ≤ 5e-11: bound 1e-10
    assert abs(earth.normal_gravity(math.pi / 2, 0.0) - GAMMA_POLE) <= 1e-10
    assert abs(earth.normal_gravity(-math.pi / 2, 0.0) - GAMMA_POLE) <= 1e-10


def test_gravity_gradient_by_finite_differences() -> None:
    """dg/dlat and dg/dh of the compiled kernel against central differences of g, and the
    magnitude kernel against the gradient kernel's g (two code paths in geo.kernels)."""
    for lat in np.deg2rad([-80.0, -30.0, 0.0, 12.0, 45.0, 70.0]):
        for h in (-400.0, 0.0, 700.0, 1e4):
            g, dlat, dh = (float(x) for x in earth.gravity_and_gradient(lat, h))
            assert kernels.normal_gravity(lat, h) == pytest.approx(g, rel=1e-15)
            d = 1e-5  # rad: truncation ~ d² g'''/6 ~ 1e-12, rounding ~ 1e-16 g/d ~ 1e-10
            num_lat = (kernels.normal_gravity(lat + d, h)
                       - kernels.normal_gravity(lat - d, h)) / (2 * d)
            assert abs(num_lat - dlat) <= 2e-10  # |dg/dlat| <= 0.052 m/s²/rad
            e = 1.0  # m: g is quadratic in h, the central difference is exact but for rounding
            num_h = (kernels.normal_gravity(lat, h + e) - kernels.normal_gravity(lat, h - e)) / (
                2 * e)
            assert abs(num_h - dh) <= 1e-14  # dg/dh is about -3.1e-6 1/s²


@pytest.mark.parametrize("lat_deg", [0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 90.0])
def test_gravity_against_exact_field(lat_deg: float) -> None:
    lat, lon = lat_deg * DEG, 0.4
    r0 = earth.lla_to_ecef(lat, lon, 0.0)
    # on the ellipsoid Somigliana is exact: limited by γ_e's printed digits (5e-11); measured 4e-12
    assert np.linalg.norm(earth.gravity_ecef(r0) - exact_normal_gravity(r0)) <= 1e-10
    C = earth.rot_enu_to_ecef(lat, lon)
    _, dg_dlat, _ = earth.gravity_and_gradient(lat, 0.0)
    for h in (1e3, 1e4):
        r = earth.lla_to_ecef(lat, lon, h)
        g_true = C.T @ exact_normal_gravity(r)
        g = earth.gravity_ecef(r)
        assert np.allclose(C.T @ g, earth.gravity_enu(lat, h), rtol=0, atol=1e-14)
        # magnitude: the height series is first order in f, m; the neglected O(f²)·2h/a·γ is
        # 3.4e-7 m/s² at 10 km (measured 7e-7): bound 2e-6 m/s²
        assert abs(np.linalg.norm(g) - np.linalg.norm(g_true)) <= 2e-6
        # the neglected north component (documented): curl-free field ⇒ g_N ≈ −h/(R_M+h)·∂γ/∂lat
        pred = -h / (earth.meridian_radius(lat) + h) * dg_dlat
        # no east component: zero up to the exact field's own accuracy (cancellation in q(u):
        # ~1e-10 relative of its ≈ 0.03 m/s² share; measured 2e-13)
        assert abs(g_true[0]) <= 1e-11
        assert abs(g_true[1] - pred) <= 0.02 * abs(pred) + 1e-12  # measured ≤ 1 %
        assert abs(pred) <= 8.2e-9 * h  # the docstring's ≈ 8.1e-9·h m/s² at 45°


def test_gravity_vectors_are_along_minus_normal() -> None:
    la, lo, hh = np.meshgrid(np.deg2rad([-70.0, -5.0, 20.0, 89.0]), [0.1, -2.9], [-50.0, 3e3])
    r = earth.lla_to_ecef(la, lo, hh)
    g = earth.gravity_ecef(r)
    n = earth.lla_to_ecef(la, lo, 0.0) / np.array([A**2, A**2, B**2])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    gm = earth.normal_gravity(la, hh)
    assert np.allclose(g, -gm[..., None] * n, rtol=0, atol=1e-14)
    assert np.array_equal(earth.gravity_enu(la, hh)[..., 2], -gm)
    assert np.array_equal(earth.gravity_ned(la, hh)[..., 2], gm)
    assert not np.any(earth.gravity_ned(la, hh)[..., :2])


# --------------------------------------------------------------------------- rates

def test_earth_rate() -> None:
    la, lo, _ = grid()
    w_e = earth.earth_rate_ecef()
    assert w_e.tolist() == [0.0, 0.0, OMEGA_EARTH]
    for rot, fn in ((earth.rot_enu_to_ecef, earth.earth_rate_enu),
                    (earth.rot_ned_to_ecef, earth.earth_rate_ned)):
        C = rot(la, lo)
        assert np.allclose(np.swapaxes(C, -1, -2) @ w_e, fn(la), rtol=0, atol=4 * EPS * OMEGA_EARTH)


@pytest.mark.parametrize("frame", ["enu", "ned"])
def test_transport_rate_is_frame_rotation_rate(frame: str) -> None:
    rot = earth.rot_enu_to_ecef if frame == "enu" else earth.rot_ned_to_ecef
    cases: list[tuple[float, float, float, list[float]]] = [
        (0.7, 0.2, 300.0, [25.0, -12.0, 1.5]), (-1.2, 2.9, 9e3, [-200.0, 80.0, -3.0]),
        (1.5, -1.0, 0.0, [3.0, 4.0, 0.0]), (0.0, 0.0, 1e5, [7e3, -1e3, 50.0])]
    for lat, lon, h, v in cases:
        C0 = rot(lat, lon)
        v_e = C0 @ np.array(v, dtype=float)
        r0 = earth.lla_to_ecef(lat, lon, h)
        dt = 0.1
        Cs = [rot(*earth.ecef_to_lla(r0 + k * dt * v_e)[:2]) for k in (-1, 1)]
        W = C0.T @ (Cs[1] - Cs[0]) / (2 * dt)  # Ċ = C [ω_en×] (ECEF-fixed rotation only)
        w_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
        w = (earth.transport_rate_enu if frame == "enu" else earth.transport_rate_ned)(lat, h, v)
        # central-difference truncation ≈ |ω|³dt²/6 (bounded by |ω|³dt²), rounding ≈ eps/dt
        wn = float(np.linalg.norm(w))
        assert np.max(np.abs(w - w_fd)) <= wn**3 * dt**2 + 1e-14


def test_transport_rate_ned_matches_enu() -> None:
    v_enu = np.array([[3.0, -4.0, 0.5], [100.0, 20.0, -1.0]])
    w_enu = earth.transport_rate_enu(0.3, 50.0, v_enu)
    v_ned = np.stack([v_enu[:, 1], v_enu[:, 0], -v_enu[:, 2]], -1)
    w_ned = earth.transport_rate_ned(0.3, 50.0, v_ned)
    assert np.array_equal(w_ned, np.stack([w_enu[:, 1], w_enu[:, 0], -w_enu[:, 2]], -1))
    assert w_enu[0, 0] == 4.0 / (earth.meridian_radius(0.3) + 50.0)  # −v_N/(R_M + h)


# --------------------------------------------------------------------------- shapes, validation

def test_scalar_shapes_and_dtype() -> None:
    assert earth.prime_vertical_radius(0.3).shape == ()
    assert isinstance(earth.meridian_radius(0.3), np.ndarray)
    assert earth.normal_gravity(0.3, 10).shape == ()
    assert earth.lla_to_ecef(0.3, 1, 10).shape == (3,)
    assert earth.lla_to_ecef(0, 0, 0).dtype == np.float64
    assert earth.ecef_to_lla([A, 0, 0]).shape == (3,)
    assert earth.rot_enu_to_ecef(0.3, 0.2).shape == (3, 3)
    assert earth.gravity_enu(0.3, 0.0).shape == (3,)
    assert earth.earth_rate_ned([0.1, 0.2]).shape == (2, 3)
    assert earth.lla_to_ecef(np.zeros((4, 1)), np.zeros(5), 0.0).shape == (4, 5, 3)


@pytest.mark.parametrize(("call", "name"), [
    (lambda: earth.prime_vertical_radius(2.0), "lat"),
    (lambda: earth.meridian_radius(-1.6), "lat"),
    (lambda: earth.lla_to_ecef(0.1, math.nan, 0.0), "lon"),
    (lambda: earth.lla_to_ecef(0.1, 0.0, math.inf), "h"),
    (lambda: earth.lla_to_ecef("x", 0.0, 0.0), "lat"),
    (lambda: earth.lla_to_ecef(0.1j, 0.0, 0.0), "lat"),
    (lambda: earth.ecef_to_lla([1.0, 2.0]), "r_e"),
    (lambda: earth.ecef_to_lla([A, 0.0, math.nan]), "r_e"),
    (lambda: earth.ecef_to_lla([A, 0.0, 0.0], method="newton"), "method"),
    (lambda: earth.ecef_to_enu([A, 0, 0], 1.7, 0.0, 0.0), "lat0"),
    (lambda: earth.enu_to_ecef([1, 2], 0.1, 0.0, 0.0), "p_enu"),
    (lambda: earth.ned_to_ecef([1, 2, math.nan], 0.1, 0.0, 0.0), "p_ned"),
    (lambda: earth.lla_to_enu(0.1, 0.0, 0.0, 0.1, math.nan, 0.0), "lon0"),
    (lambda: earth.normal_gravity(0.1, math.nan), "h"),
    (lambda: earth.gravity_ecef([[A, 0.0]]), "r_e"),
    (lambda: earth.transport_rate_enu(0.1, 0.0, [1.0, 2.0]), "v_enu"),
    (lambda: earth.transport_rate_ned(0.1, -7e6, [1.0, 2.0, 0.0]), "h"),
    (lambda: earth.earth_rate_enu(math.inf), "lat"),
])
def test_invalid_inputs_name_the_parameter(call: object, name: str) -> None:
    with pytest.raises(InputError, match=rf"^{name}: "):
        call()  # type: ignore[operator]
