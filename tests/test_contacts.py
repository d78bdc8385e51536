"""The defect contacts of docs/model.md ("Contacts of a disc with a polyline") as the kernel's scalar functions,
each against a plain-numpy evaluation of the document's formulas written here independently (distances from the
partner circle's centre to a point, to a chord, to an arc; the deflection; the clamping of a face's extremum
to its ends); a rectangular outer-race defect through ``defect_pass`` itself: the paper's contacts exactly; and
``defect_pass`` on every kind of defect and several profiles against the local extrema of the distance found by
sampling the polyline.

The functions are ``inline="always"`` numba functions; called from Python each compiles on its own."""

import math

import numpy as np
import pytest

from spallsim.gen import BallDefect, Bearing, Case, InnerRaceDefect, Operating, OuterRaceDefect, rounded_profile
from spallsim.gen import equations as eq
from spallsim.gen.defects import roles
from spallsim.gen.packing import _KernelInputs

RNG_SEED = 15
KINDS = (float(eq.KIND_OUTER), float(eq.KIND_INNER), float(eq.KIND_BALL_OUT), float(eq.KIND_BALL_IN))


def _rng():
    return np.random.default_rng(RNG_SEED)


# --- independent references -------------------------------------------------------------------------------------

def _segment_samples(a, b, n=200_001):
    s = np.linspace(0.0, 1.0, n)[:, None]
    return np.asarray(a) + s * (np.asarray(b) - np.asarray(a))


def _arc_samples(o, r, a0, a1, n=200_001):
    ang = np.linspace(a0, a1, n)
    return np.asarray(o) + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)


def _deflection(dist, r_partner, concave):
    """docs/model.md: delta = R_q - |q - c| for a convex partner, |q - c| - R_q for a concave one."""
    return dist - r_partner if concave else r_partner - dist


# --- corner and surface contact ---------------------------------------------------------------------------------

@pytest.mark.parametrize("concave", [False, True])
@pytest.mark.parametrize("fn", [eq.corner_contact, eq.surface_contact], ids=["corner", "surface"])
def test_point_contacts_are_the_partner_circle_against_the_point(fn, concave):
    rng = _rng()
    for _ in range(200):
        q = rng.normal(size=2) * 10.0 ** rng.uniform(-4, 0)
        c = q + rng.normal(size=2) * 10.0 ** rng.uniform(-5, -1)
        r = 10.0 ** rng.uniform(-4, -1)
        wx, wy, dist, pen = fn(q[0], q[1], c[0], c[1], r, concave)
        assert (wx, wy) == (q[0] - c[0], q[1] - c[1])  # from the contact towards the partner's centre
        ref = math.hypot(q[0] - c[0], q[1] - c[1])
        assert dist == pytest.approx(ref, rel=1e-14)
        assert pen == pytest.approx(_deflection(ref, r, concave), rel=1e-12, abs=1e-16)


def test_point_contact_edge_cases():
    assert eq.corner_contact(3.0, 4.0, 0.0, 0.0, 5.0, False) == (3.0, 4.0, 5.0, 0.0)  # just touching
    assert eq.corner_contact(3.0, 4.0, 0.0, 0.0, 6.0, False)[3] == 1.0
    assert eq.corner_contact(3.0, 4.0, 0.0, 0.0, 6.0, True)[3] == -1.0  # concave: inside the raceway, no contact
    assert eq.surface_contact(0.0, 0.0, 0.0, 2.0, 1.0, True) == (0.0, -2.0, 2.0, 1.0)


# --- face extremum: straight chords -----------------------------------------------------------------------------

def _chord_cases(rng):
    """(a, a', q, t): q built from its foot parameter t along a -> a' and a perpendicular offset."""
    cases = []
    for t in list(rng.uniform(-1.0, 2.0, 150)) + [0.5, -1e-3, 1e-3, 1 - 1e-3, 1 + 1e-3]:
        a = rng.normal(size=2)
        e = rng.normal(size=2) * 10.0 ** rng.uniform(-4, 0)
        n = np.array([-e[1], e[0]]) / np.hypot(*e)
        h = rng.uniform(-2, 2) * np.hypot(*e)
        cases.append((a, a + e, a + t * e + h * n, t))
    return cases


def test_chord_extremum_is_the_foot_of_the_perpendicular_clamped_to_the_ends():
    for a, b, q, t in _chord_cases(_rng()):
        at_start, at_end, interior, cx, cy = eq.chord_extremum(a[0], a[1], b[0], b[1], q[0], q[1])
        assert (at_start, at_end, interior) == (t <= 0.0, t >= 1.0, 0.0 < t < 1.0)
        # the nearest point of the segment, found by sampling it
        pts = _segment_samples(a, b)
        d = np.hypot(*(pts - q).T)
        i = int(np.argmin(d))
        if interior:
            assert 0 < i < len(pts) - 1
            np.testing.assert_allclose([cx, cy], a + t * (b - a), rtol=0, atol=1e-12 * (1 + np.abs(a).max()))
            dist = eq.surface_contact(q[0], q[1], cx, cy, 1.0, False)[2]
            assert dist == pytest.approx(d.min(), rel=1e-8, abs=1e-15)
            # the distance to the line: the perpendicular offset
            along = np.dot(q - a, b - a) / np.dot(b - a, b - a)
            assert dist == pytest.approx(np.hypot(*(q - a - along * (b - a))), rel=1e-9, abs=1e-15)
        else:
            assert i == (0 if at_start else len(pts) - 1)


@pytest.mark.parametrize("a, b, q, expected", [
    ((0.0, 0.0), (2.0, 0.0), (0.0, 0.7), (True, False, False)),  # projects exactly onto the start vertex
    ((0.0, 0.0), (2.0, 0.0), (2.0, -0.3), (False, True, False)),  # exactly onto the end vertex
    ((1.0, 1.0), (3.0, 2.0), (0.5, 2.0), (True, False, False)),  # onto the start of a slanted chord
    ((1.0, 1.0), (3.0, 2.0), (2.5, 3.0), (False, True, False)),  # onto its end
    ((1.0, 1.0), (3.0, 2.0), (1.5, 2.5), (False, False, True)),  # onto its middle
    ((0.0, 0.0), (2.0, 0.0), (-1.0, 0.5), (True, False, False)),  # beyond the start
    ((0.0, 0.0), (2.0, 0.0), (5.0, 0.5), (False, True, False)),  # beyond the end
])
def test_chord_extremum_edge_cases(a, b, q, expected):
    at_start, at_end, interior, cx, cy = eq.chord_extremum(*a, *b, *q)
    assert (at_start, at_end, interior) == expected
    if interior:
        assert (cx, cy) == (2.0, 1.5)


def test_chord_against_a_concave_partner_clamps_to_the_farther_end():
    rng = _rng()
    for _ in range(150):
        a, b, q = rng.normal(size=(3, 2))
        at_start, at_end, interior, _, _ = eq.chord_extremum_concave(a[0], a[1], b[0], b[1], q[0], q[1])
        d = np.hypot(*(_segment_samples(a, b, 20_001) - q).T)
        assert not interior  # the farthest point of a chord is one of its ends
        assert d.max() == max(d[0], d[-1])
        assert at_start == (np.hypot(*(a - q)) >= np.hypot(*(b - q))) and at_end == (not at_start)
    # a tie (q on the perpendicular bisector) clamps to the start
    assert eq.chord_extremum_concave(-1.0, 0.0, 1.0, 0.0, 0.0, 5.0)[:3] == (True, False, False)


# --- face extremum: arcs ----------------------------------------------------------------------------------------

def _arc_case(rng, sign, concave):
    """An arc about o from angle a0 over a span in the layout direction, and a partner centre q whose contact
    direction u (docs/model.md: from o towards q for a convex partner, from q through o for a concave one)
    lies at angle beta."""
    o = rng.normal(size=2) * 1e-2
    r = rng.uniform(1e-3, 3e-2)
    a0 = rng.uniform(-np.pi, np.pi)
    span = rng.uniform(1e-3, 0.7)
    beta = a0 + sign * span * rng.uniform(-0.5, 1.5)
    u = np.array([np.cos(beta), np.sin(beta)])
    d = rng.uniform(0.2, 2.0) * r
    q = o - d * u if concave else o + d * u
    return o, r, a0, a0 + sign * span, beta, u, q


@pytest.mark.parametrize("concave", [False, True])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_arc_extremum_lies_in_the_contact_direction_clamped_to_the_ends(sign, concave):
    rng = _rng()
    for _ in range(100):
        o, r, a0, a1, beta, u, q = _arc_case(rng, sign, concave)
        c0, s0, c1, s1 = np.cos(a0), np.sin(a0), np.cos(a1), np.sin(a1)
        at_start, at_end, interior, cx, cy = eq.arc_extremum(sign, c0, s0, c1, s1, u[0], u[1], o[0], o[1], r)
        past_start, before_end = sign * (beta - a0) > 0.0, sign * (a1 - beta) > 0.0
        assert (at_start, at_end, interior) == (not past_start, not before_end, past_start and before_end)
        np.testing.assert_allclose([cx, cy], o + r * u, rtol=0, atol=1e-15)
        # the extremum of the distance from q over the sampled arc: nearest (convex) or farthest (concave)
        d = np.hypot(*(_arc_samples(o, r, a0, a1) - q).T)
        i = int(np.argmax(d) if concave else np.argmin(d))
        if interior:
            dist = eq.surface_contact(q[0], q[1], cx, cy, r, concave)[2]
            assert dist == pytest.approx(d[i], rel=1e-8)
            assert dist == pytest.approx(np.hypot(*(q - o)) + r if concave else abs(np.hypot(*(q - o)) - r),
                                         rel=1e-9)
        else:
            assert i == (0 if at_start else len(d) - 1)


def test_arc_extremum_edge_cases():
    """A contact direction exactly on a vertex's direction is clamped to it, not inside the face."""
    half = math.cos(math.pi / 2), math.sin(math.pi / 2)
    # from (1, 0) to (0, 1), counter-clockwise
    assert eq.arc_extremum(1.0, 1.0, 0.0, *half, 1.0, 0.0, 0.0, 0.0, 2.0) == (True, False, False, 2.0, 0.0)
    assert eq.arc_extremum(1.0, 1.0, 0.0, *half, *half, 0.0, 0.0, 2.0)[:3] == (False, True, False)
    c = math.sqrt(0.5)
    assert eq.arc_extremum(1.0, 1.0, 0.0, *half, c, c, 1.0, 1.0, 2.0) == (False, False, True, 1.0 + 2 * c,
                                                                          1.0 + 2 * c)
    # laid out clockwise (sign -1, the inner race): the same arc traversed the other way
    assert eq.arc_extremum(-1.0, *half, 1.0, 0.0, c, c, 0.0, 0.0, 1.0)[:3] == (False, False, True)
    assert eq.arc_extremum(-1.0, *half, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)[:3] == (False, True, False)
    # beyond the start and beyond the end
    assert eq.arc_extremum(1.0, 1.0, 0.0, *half, c, -c, 0.0, 0.0, 1.0)[:3] == (True, False, False)
    assert eq.arc_extremum(1.0, 1.0, 0.0, *half, -c, c, 0.0, 0.0, 1.0)[:3] == (False, True, False)


def test_face_extremum_dispatches_on_the_face_and_the_partner():
    rng = _rng()
    for _ in range(50):
        (x0, y0), (x1, y1), (qx, qy) = rng.normal(size=(3, 2))
        a0, a1 = math.atan2(y0, x0), math.atan2(y1, x1)
        c0, s0, c1, s1 = math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1)
        ux, uy = qx / math.hypot(qx, qy), qy / math.hypot(qx, qy)
        sign = 1.0 if a1 > a0 else -1.0
        args = (sign, x0, y0, c0, s0, x1, y1, c1, s1, 0.7, 0.0, 0.0, ux, uy, qx, qy)
        assert eq.face_extremum(True, False, *args) == eq.arc_extremum(sign, c0, s0, c1, s1, ux, uy, 0.0, 0.0, 0.7)
        assert eq.face_extremum(True, True, *args) == eq.arc_extremum(sign, c0, s0, c1, s1, ux, uy, 0.0, 0.0, 0.7)
        assert eq.face_extremum(False, False, *args) == eq.chord_extremum(x0, y0, x1, y1, qx, qy)
        assert eq.face_extremum(False, True, *args) == eq.chord_extremum_concave(x0, y0, x1, y1, qx, qy)


# --- partner, span, force ---------------------------------------------------------------------------------------

def test_defect_partner_is_the_documented_circle_and_direction():
    rng = _rng()
    for _ in range(50):
        phi = rng.uniform(-np.pi, np.pi)
        rho = rng.uniform(0.015, 0.03)
        e = np.array([np.cos(phi), np.sin(phi)])
        b = rho * e
        p = rng.normal(size=2) * 1e-5  # the inner race's centre
        dx, dy = b - p
        inv_dist = 1.0 / math.sqrt(dx * dx + dy * dy)
        n = (b - p) / np.hypot(*(b - p))
        ref = {eq.KIND_OUTER: (np.zeros(2), b, e), eq.KIND_INNER: (p, b, n),
               eq.KIND_BALL_OUT: (b, np.zeros(2), e), eq.KIND_BALL_IN: (b, p, -n)}
        for kind in KINDS:
            got = eq.defect_partner(kind, b[0], b[1], p[0], p[1], e[0], e[1], dx, dy, inv_dist)
            np.testing.assert_allclose(got, np.concatenate(ref[int(kind)]), rtol=1e-14, atol=1e-20)


def test_partner_radius_adds_the_ball_deviation_only_where_the_ball_is_the_partner():
    assert [eq.partner_radius(k, 4e-3, 1e-6) for k in KINDS] == [4e-3 + 1e-6, 4e-3 + 1e-6, 4e-3, 4e-3]


def test_span_cross_is_positive_for_a_direction_past_the_other():
    rng = _rng()
    for _ in range(100):
        a1, da = rng.uniform(-np.pi, np.pi), rng.uniform(-3.0, 3.0)
        for sign in (1.0, -1.0):
            x = eq.span_cross(sign, math.cos(a1), math.sin(a1), math.cos(a1 + da), math.sin(a1 + da))
            assert x == pytest.approx(sign * math.sin(da), abs=1e-15)


def test_contact_force_is_hertz_along_the_contact_normal():
    rng = _rng()
    for _ in range(50):
        k, pen = 10.0 ** rng.uniform(9, 11), 10.0 ** rng.uniform(-8, -4)
        w = rng.normal(size=2)
        q, fx, fy = eq.contact_force(k, pen, w[0], w[1], math.hypot(*w))
        assert q == pytest.approx(k * pen ** 1.5, rel=1e-14)
        np.testing.assert_allclose([fx, fy], q * w / np.hypot(*w), rtol=1e-14)


def test_distribute_force_sends_each_contact_to_the_ball_and_the_inner_race():
    """The radial part on the ball; the whole vector, reversed, on the inner race for an inner-race defect; a ball
    defect's inner contact pushes the inner race and, reversed, the ball."""
    f, e = np.array([3.0, -2.0]), np.array([0.6, 0.8])
    radial = float(f @ e)
    expect = {eq.KIND_OUTER: (radial, 0.0, 0.0), eq.KIND_INNER: (radial, -f[0], -f[1]),
              eq.KIND_BALL_OUT: (radial, 0.0, 0.0), eq.KIND_BALL_IN: (-radial, f[0], f[1])}
    for kind in KINDS:
        got = eq.distribute_force(kind, f[0], f[1], e[0], e[1], 1.0, 10.0, 20.0)
        np.testing.assert_allclose(got, np.add((1.0, 10.0, 20.0), expect[int(kind)]), rtol=1e-15)


def test_roles_collect_into_their_own_row():
    for role, at in ((eq.ROLE_ENTRY, 0), (eq.ROLE_BOTTOM, 1), (eq.ROLE_EXIT, 2)):
        acc = [-1.0, -1.0, -1.0]
        acc[at] = 2.0
        assert eq.max_by_role(float(role), 2.0, -1.0, -1.0, -1.0) == tuple(acc)
        acc = [1.0, 1.0, 1.0]
        acc[at] = 3.0
        assert eq.add_by_role(float(role), 2.0, 1.0, 1.0, 1.0) == tuple(acc)


# --- a rectangular outer-race defect through defect_pass ---------------------------------------------------------

B = Bearing.from_catalog("6205")
DEPTH = 0.25e-3


def test_rectangular_outer_race_defect_gives_exactly_the_papers_contacts():
    """docs/model.md, "Outer-race defects": the bottom arc at r_o + depth under the ball centre and the two rim
    corners as disc-against-point contacts, while the ball centre is inside the span; nothing outside it."""
    lengths = (1.1e-3,) * 4 + (6.93e-3,) * 4
    # (fraction of the span, ball displacement u = rho - rho_nom) per lane
    where = [(0.5, 0.02e-3), (0.5, 0.05e-3), (0.05, 0.01e-3), (0.97, 0.03e-3),
             (0.5, DEPTH + 1e-5), (0.02, 0.01e-3), (0.95, DEPTH + 2e-6), (1.2, 0.01e-3)]
    cases = [Case(B, OuterRaceDefect(x * 1e3, DEPTH * 1e3), Operating(1200, 1000)) for x in lengths]
    ki = _KernelInputs.of(cases, 0.1)
    nb_ = B.n_balls
    nv = 3 + nb_
    r_o, r_b, r_i = B.r_outer_m, B.r_ball_m, B.r_inner_m
    rho_nom = r_o - r_b
    Y = np.zeros((eq.n_states(nb_), eq.LANES))
    phi_en = -0.5 * np.pi - 0.5 * np.array(lengths) / r_o  # entry edge: the centre at the bottom, -90 deg
    phi_ex = phi_en + np.array(lengths) / r_o
    phi = phi_en + np.array([w[0] for w in where]) * (phi_ex - phi_en)
    u = np.array([w[1] for w in where])
    Y[2 * nv], Y[2 * nv + 1] = np.cos(phi), np.sin(phi)  # ball 0 sits at the cage angle
    Y[3] = u
    slot = np.zeros((ki.n_slot, 3, eq.LANES), dtype=np.int64)
    slot[0, eq.SLOT_BALL], slot[0, eq.SLOT_ENTRY], slot[0, eq.SLOT_ACTIVE] = 0, 0, 1
    dY = np.zeros_like(Y)
    diag = np.full((ki.n_slot, eq.N_DIAG, eq.LANES), np.nan)
    work = np.full((eq.N_W, nb_, eq.LANES), 7.0)
    eq.defect_pass(Y, ki.P, ki.CA, ki.SA, ki.GE, ki.GV, slot, dY, diag, work)

    k_out, im_b = ki.P[eq.K_OUT], ki.P[eq.IM_B]
    hertz = lambda k, d: k * np.maximum(d, 0.0) ** 1.5  # noqa: E731
    rho = rho_nom + u
    ball = rho * np.stack([np.cos(phi), np.sin(phi)])
    e = ball / rho
    inside = (phi > phi_en) & (phi < phi_ex)
    assert inside.tolist() == [True] * 7 + [False]
    d = diag[0]
    np.testing.assert_array_equal(d[eq.X_EN] > 0, phi > phi_en)
    np.testing.assert_array_equal(d[eq.X_EX] > 0, phi < phi_ex)
    # surface contact on the bottom arc r_o + depth, straight under the ball centre
    pen_bottom = rho + r_b - r_o - DEPTH
    force = hertz(k_out, pen_bottom) * -1.0  # along -e_j on the ball: all of it radial
    # corner contacts with the rim corners C_en, C_ex at radius r_o
    for row, q_row, ang in ((eq.D_EN, eq.Q_EN, phi_en), (eq.D_EX, eq.Q_EX, phi_ex)):
        corner = r_o * np.stack([np.cos(ang), np.sin(ang)])
        w = ball - corner
        dist = np.hypot(*w)
        pen = r_b - dist
        np.testing.assert_allclose(d[row][inside], pen[inside], rtol=0, atol=1e-15)
        np.testing.assert_allclose(d[q_row][inside], hertz(k_out, pen)[inside], rtol=1e-9, atol=1e-9)
        force = force + hertz(k_out, pen) * np.sum(w * e, axis=0) / dist
    np.testing.assert_allclose(d[eq.D_BOT][inside], pen_bottom[inside], rtol=0, atol=1e-15)
    np.testing.assert_allclose(d[eq.Q_BOT][inside], hertz(k_out, pen_bottom)[inside], rtol=1e-9, atol=1e-9)
    d_in = r_i + r_b - rho
    d_any = np.max([d[eq.D_EN], d[eq.D_BOT], d[eq.D_EX], d_in], axis=0)
    np.testing.assert_allclose(d[eq.D_ANY][inside], d_any[inside], rtol=0, atol=1e-15)
    # the configurations exercise every contact: both corners and the bottom, in contact and not
    touching = np.stack([d[eq.Q_EN], d[eq.Q_BOT], d[eq.Q_EX]])[:, inside] > 0
    assert touching.any(axis=1).all() and (~touching).any(axis=1).all()
    # the ball: the defect's contacts replace the outer raceway's (the correction adds back its Hertz force)
    expect = im_b * (hertz(k_out, u) + force)
    np.testing.assert_allclose(dY[nv + 3][inside], expect[inside], rtol=1e-9)
    # nothing on the inner race, no other ball touched, the work rows back at their defaults
    assert not dY[nv].any() and not dY[nv + 1].any()
    assert not np.delete(dY, nv + 3, axis=0).any()
    np.testing.assert_array_equal(work[[eq.W_MIN, eq.W_MOUT, eq.W_FR, eq.W_TOUCH], 0],
                                  np.array([1.0, 1.0, 0.0, 0.0])[:, None] * np.ones(eq.LANES))
    # outside the span: no contact at all
    out = ~inside
    np.testing.assert_array_equal(d[eq.D_EN:eq.Q_EN][:, out], eq.OUTSIDE)
    np.testing.assert_array_equal(d[eq.Q_EN:][:, out], 0.0)
    assert dY[nv + 3][out].tolist() == [0.0]


# --- any profile, every kind: the kernel's contacts are the local extrema of the distance ---------------------

def _brute_extrema(verts, arcs, o, q, concave, n=8001):
    """Points of the polyline (vertices ``verts``, face k an arc about o where ``arcs[k]``) where the distance
    from q has a local minimum (convex partner) or maximum (concave), found by sampling it; the smooth raceway
    beyond the first and last vertex clamps to them. Returns [(distance, point, ("vertex" | "face", index))]."""
    pts, labels = [], []
    for k in range(len(verts) - 1):
        a, b = verts[k], verts[k + 1]
        s = np.linspace(0.0, 1.0, n)[:-1]
        if arcs[k]:
            r = np.hypot(*(a - o))
            t0 = math.atan2(*(a - o)[::-1])
            dt = (math.atan2(*(b - o)[::-1]) - t0 + np.pi) % (2 * np.pi) - np.pi  # the short way round
            seg = o + r * np.stack([np.cos(t0 + s * dt), np.sin(t0 + s * dt)], axis=1)
        else:
            seg = a + s[:, None] * (b - a)
        pts.append(seg)
        labels += [("vertex", k)] + [("face", k)] * (n - 2)
    pts.append(verts[-1:])
    labels.append(("vertex", len(verts) - 1))
    pts = np.concatenate(pts)
    d = np.hypot(*(pts - q).T)
    f = -d if concave else d
    found = []
    for i in range(len(f)):
        left = i == 0 or f[i] < f[i - 1]
        right = i == len(f) - 1 or f[i] <= f[i + 1]
        if left and right:
            found.append((d[i], pts[i], labels[i]))
    return found


# (fraction of the span where the contact direction lies, ball displacement u) per lane
_U = [(0.5, 0.03e-3), (0.5, 0.12e-3), (0.04, 0.01e-3), (0.15, 0.05e-3), (0.3, 0.1e-3), (0.7, 0.15e-3),
      (0.9, 0.04e-3), (0.985, 0.01e-3)]
_PROFILES = {"rectangular": ((0, 0), (0, 1), (1, 1), (1, 0)), "sloped": ((0, 0), (0.2, 1), (0.8, 1), (1, 0)),
             "v": ((0, 0), (0.5, 1), (1, 0)), "rounded": None,
             "custom": ((0, 0), (0.1, 0.8), (0.5, 1), (0.9, 0.7), (1, 0))}


@pytest.mark.parametrize("profile", list(_PROFILES))
@pytest.mark.parametrize("where", ["outer", "inner", "ball_out", "ball_in"])
def test_defect_pass_contacts_are_the_local_extrema_of_the_distance(where, profile):
    prof = _PROFILES[profile] or rounded_profile(9)
    length, depth = 2.0e-3, 0.2e-3
    make = {"outer": OuterRaceDefect, "inner": InnerRaceDefect, "ball_out": BallDefect, "ball_in": BallDefect}
    defect = make[where](length * 1e3, depth * 1e3, profile=prof)
    ki = _KernelInputs.of([Case(B, defect, Operating(1200, 1000))] * eq.LANES, 0.1)
    entry = 1 if where == "ball_in" else 0
    nb_ = B.n_balls
    nv = 3 + nb_
    r_o, r_b, r_i = B.r_outer_m, B.r_ball_m, B.r_inner_m
    k_in, k_out = B.hertz_constants()
    # the body, its polyline (docs/model.md, "Defects as polylines") and the partner, per kind
    r_s, out, sign, o_is_ball = {"outer": (r_o, 1.0, 1.0, False), "inner": (r_i, -1.0, -1.0, False),
                                 "ball_out": (r_b, -1.0, 1.0, True), "ball_in": (r_b, -1.0, 1.0, True)}[where]
    span = length / r_s
    x = np.array([p[0] for p in prof], dtype=float)
    dep = np.array([p[1] for p in prof], dtype=float)
    arcs = dep[:-1] == dep[1:]
    v_roles, f_roles = roles(prof)
    hertz = lambda k, d: k * max(d, 0.0) ** 1.5  # noqa: E731
    Y = np.zeros((eq.n_states(nb_), eq.LANES))
    p = np.array([3e-6, -5e-6])  # the inner race's centre, off the bearing's
    Y[0], Y[1] = p[:, None]
    frames, balls = [], []
    for lane, (frac, u) in enumerate(_U):
        if where == "outer":
            frame = -0.5 * np.pi - 0.5 * span  # the entry edge, the defect centred at the bottom
            phi, u_ball = frame + frac * span, u
        elif where == "inner":
            frame = -0.5 * np.pi + 0.5 * span  # the leading edge; the shaft at its start (Phi = 0)
            phi, u_ball = frame - frac * span, -u
        else:
            phi = -0.5 * np.pi
            turn = -frac * span + (np.pi if where == "ball_in" else 0.0)  # the frame about the ball's direction
            Y[2 * nv + 3, lane] = (turn - ki.GE[entry, eq.GE_PHI0, lane]) / ki.GE[entry, eq.GE_RATE, lane]
            frame, u_ball = phi + turn, u if where == "ball_out" else -u
        Y[2 * nv, lane], Y[2 * nv + 1, lane] = math.cos(phi), math.sin(phi)
        Y[3, lane] = u_ball
        frames.append(frame)
        balls.append((r_o - r_b + u_ball) * np.array([math.cos(phi), math.sin(phi)]))
    slot = np.zeros((ki.n_slot, 3, eq.LANES), dtype=np.int64)
    slot[0, eq.SLOT_ENTRY], slot[0, eq.SLOT_ACTIVE] = entry, 1
    dY = np.zeros_like(Y)
    diag = np.full((ki.n_slot, eq.N_DIAG, eq.LANES), np.nan)
    work = np.empty((eq.N_W, nb_, eq.LANES))
    eq.defect_pass(Y, ki.P, ki.CA, ki.SA, ki.GE, ki.GV, slot, dY, diag, work)

    touched = 0
    for lane in range(eq.LANES):
        ball = balls[lane]
        o = {"outer": np.zeros(2), "inner": p}.get(where, ball)
        q, r_q, concave, k = {"outer": (ball, r_b, False, k_out), "inner": (ball, r_b, False, k_in),
                              "ball_out": (np.zeros(2), r_o, True, k_out), "ball_in": (p, r_i, False, k_in)}[where]
        ang = frames[lane] + sign * x * span
        verts = o + (r_s + out * dep * depth)[:, None] * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        assert diag[0, eq.X_EN, lane] > 0 and diag[0, eq.X_EX, lane] > 0
        pen_max = [eq.OUTSIDE] * 3
        q_sum = [0.0] * 3
        e = ball / np.hypot(*ball)
        fr, f_inner = 0.0, np.zeros(2)  # radial force on the ball, force on the inner race
        for dist, c, (what, i) in _brute_extrema(verts, arcs, o, q, concave):
            role = (v_roles if what == "vertex" else f_roles)[i]
            pen = _deflection(dist, r_q, concave)
            pen_max[role] = max(pen_max[role], pen)
            force = k * max(pen, 0.0) ** 1.5
            q_sum[role] += force
            f = force * (q - c) / dist  # on the partner, from the contact towards its centre
            if where == "ball_in":  # the partner is the inner race; the ball takes the reaction
                fr, f_inner = fr - f @ e, f_inner + f
            else:  # the partner is the ball, or the concave outer race pushing on the ball
                fr += f @ e
                f_inner = f_inner - f if where == "inner" else f_inner
        got = diag[0, [eq.D_EN, eq.D_BOT, eq.D_EX], lane]
        np.testing.assert_allclose(got, pen_max, rtol=0, atol=2e-10, err_msg=f"lane {lane}")
        np.testing.assert_allclose(diag[0, [eq.Q_EN, eq.Q_BOT, eq.Q_EX], lane], q_sum, rtol=1e-5, atol=1e-2,
                                   err_msg=f"lane {lane}")
        touched += sum(x > 0 for x in q_sum)
        # the defect's contacts replace the raceway contact on its side (the correction undoes what the ball
        # loop gave: the outer raceway's push, or the inner raceway's force on the ball and on the inner race)
        if where in ("outer", "ball_out"):
            ball_row = hertz(k_out, Y[3, lane]) + fr
        else:
            x_j = np.hypot(*(ball - p))
            q_in = hertz(k_in, r_i + r_b - x_j) / x_j
            ball_row = -q_in * (ball - p) @ e + fr
            f_inner = f_inner + q_in * (ball - p)
        scale = k * 1e-15 + abs(ball_row)
        assert dY[nv + 3, lane] == pytest.approx(ki.P[eq.IM_B, lane] * ball_row, rel=1e-4, abs=1e-4 * scale)
        np.testing.assert_allclose(dY[[nv, nv + 1], lane], f_inner, rtol=1e-4, atol=1e-4 * scale)
    assert touched  # some lanes do touch
