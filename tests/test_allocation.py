"""Position allocation on the paper's Table 1 start (Section 3.3, Section 4)."""
import itertools
import math

import numpy as np
import pytest

from assembly.allocation import PathTable, allocate_optimal, allocate_paper, matching_degree
from assembly.dubins import closest_approach, path_crossings, planning_radius_m
from assembly.formation import PAPER_LOOSE_OFFSETS_M, PAPER_REFERENCE_POINT_M, assembly_points
from assembly.topology import TopologyParams

POS = np.array([[-9000, -500, 3000], [-10000, 1000, 3000], [-10000, -1000, 3000],
                [7000, 6000, 3000], [7000, -6000, 3000]], float)
YAW = np.radians([100.0, 45.0, -45.0, 150.0, -150.0])
PTS = assembly_points(PAPER_REFERENCE_POINT_M, PAPER_LOOSE_OFFSETS_M, 0.0, 5)
R = planning_radius_m(math.radians(30))
CLIMB = math.radians(5)
FIXED = {2: 2, 3: 3}


@pytest.fixture(scope="module")
def table():
    return PathTable(POS, YAW, PTS, 0.0, R, CLIMB)


@pytest.fixture(scope="module")
def paper(table):
    return allocate_paper(POS, YAW, PTS, 0.0, R, CLIMB, FIXED, table=table)


def test_paper_allocation_distinct_fixed_and_crossing_free(paper):
    a = paper.assignment
    assert sorted(a.tolist()) == [0, 1, 2, 3, 4]
    assert a[1] == 1 and a[2] == 2
    assert paper.feasible
    free = [0, 3, 4]
    for i, j in itertools.combinations(free, 2):  # independent re-check on finer polylines
        assert path_crossings(paper.paths[i], paper.paths[j], step_m=10.0) == []
    for i, p in enumerate(paper.paths):  # each path goes from the start to its point
        assert np.allclose(p.start[:2], POS[i, :2]) and np.allclose(p.end[:2], PTS[a[i], :2], atol=1e-6)
        assert abs(p.end[2]) < 1e-9  # arrives at the formation heading (north)


def test_fixed_2_and_3_cross_at_similar_times_within_comm_radius(paper):
    cr = path_crossings(paper.paths[1], paper.paths[2])
    assert len(cr) >= 1
    c = cr[0]
    assert abs(c.s_a_m - c.s_b_m) / 150.0 < 10.0  # they reach the crossing within 10 s of each other
    ap = closest_approach(paper.paths[1], paper.paths[2], 150.0, 150.0, dt_s=0.1)
    assert ap.distance_m < TopologyParams().comm_radius_m
    assert ap.distance_m < 150.0  # a collision course without the potential field
    assert [c for c in paper.exempt_crossings if (c[0], c[1]) == (1, 2)]


def test_optimal_is_no_longer_and_is_the_best_crossing_free(table, paper):
    opt = allocate_optimal(POS, YAW, PTS, 0.0, R, CLIMB, FIXED, table=table)
    assert opt.feasible and opt.assignment[1] == 1 and opt.assignment[2] == 2
    assert opt.lengths_m.sum() <= paper.lengths_m.sum() + 1e-6
    best = math.inf
    for perm in itertools.permutations([0, 3, 4]):  # brute force with independent crossing checks
        a = np.array([perm[0], 1, 2, perm[1], perm[2]])
        paths = [table.paths[i][a[i]] for i in range(5)]
        if any(path_crossings(paths[i], paths[j], 20.0) for i, j in itertools.combinations([0, 3, 4], 2)):
            continue
        best = min(best, sum(p.length for p in paths))
    assert opt.lengths_m.sum() == pytest.approx(best, rel=1e-12)
    mx = allocate_optimal(POS, YAW, PTS, 0.0, R, CLIMB, FIXED, objective="max", table=table)
    assert mx.feasible and mx.lengths_m.max() <= opt.lengths_m.max() + 1e-6


def test_reallocation_loop_reports_reasons_and_is_deterministic():
    # a tight radius-free case where the first greedy pick crosses: swap two aircraft's headings
    yaw = YAW.copy()
    a1 = allocate_paper(POS, yaw, PTS, 0.0, 3000.0, CLIMB, FIXED)
    a2 = allocate_paper(POS, yaw, PTS, 0.0, 3000.0, CLIMB, FIXED)
    assert np.array_equal(a1.assignment, a2.assignment) and a1.changes == a2.changes
    assert a1.feasible and len(a1.changes) >= 1  # at R = 3000 m the first choice crosses (measured)
    assert all("crosses" in c and "lowered" in c for c in a1.changes)


def test_strict_rule_against_fixed_paths_is_infeasible_on_table1(table):
    res = allocate_paper(POS, YAW, PTS, 0.0, R, CLIMB, FIXED, table=table, check_against_fixed=True)
    assert not res.feasible and res.changes[-1].startswith("no crossing-free allocation")


def test_matching_degree_hand_case_and_invariances():
    x = np.array([[0.0, 0, 0], [1000, 0, 0], [2000, 0, 0]])
    th = matching_degree(x, x)
    # Theta[0, 2]: j = 1 only: aircraft sign (+, 0->+1, 0->+1) vs point sign (-, +1, +1): 2 of 3,
    # scaled by (N-1)/1 = 2; Theta[0, 0]: j = 1, 2 all agree: 6 * 2/2
    assert th[0, 2] == pytest.approx(4.0) and th[0, 0] == pytest.approx(6.0)
    rng = np.random.default_rng(4)
    for _ in range(20):
        pts = rng.uniform(-5000, 5000, (6, 3))
        th = matching_degree(pts, pts)  # aircraft already in the points' arrangement
        assert np.allclose(np.diag(th), 3 * 5) and np.all(np.diag(th) >= th.max(axis=1))
        pos = rng.uniform(-5000, 5000, (6, 3))
        assert np.array_equal(matching_degree(pos, pts), matching_degree(3.0 * pos + 777.0, pts))


@pytest.mark.parametrize("kwargs,match", [
    (dict(points_m=PTS[:4]), "4 assembly points for 5 aircraft"),
    (dict(yaw_rad=np.array([0.0, np.nan, 0, 0, 0])), "yaw_rad"),
    (dict(fixed={2: 2, 3: 2}), "same point"),
    (dict(fixed={7: 1}), "1..5"),
])
def test_bad_input(kwargs, match):
    args = dict(positions_m=POS, yaw_rad=YAW, points_m=PTS, goal_heading_rad=0.0, radius_m=R,
                max_climb_angle_rad=CLIMB, fixed=FIXED)
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        allocate_paper(**args)
