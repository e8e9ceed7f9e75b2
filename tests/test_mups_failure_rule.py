"""The failure rule's compiled passes (trajectory.failure_tests, freeze_failed) against the rule written
out in plain numpy, on random records with NaN, ±inf, MuJoCo warnings, near-threshold forces and pitches."""
import numpy as np

from objectives.mups import constants as C
from objectives.mups.trajectory import empty_trajectory, failure_tests, freeze_failed


def _plain_failure_tests(q_end, v_end, forces, counts, counts0, pitch_limit):
    """The rule as numpy statements (facts §1.4): termination force, non-finite state, warnings, pitch."""
    hit = (forces * forces).sum(axis=3) > C.TERMINATION_FORCE ** 2
    finite = np.isfinite(q_end).all(axis=2) & np.isfinite(v_end).all(axis=2)
    warned = counts.sum(axis=2) > counts0
    diverged = ~finite | warned
    with np.errstate(invalid="ignore"):
        failed = diverged | hit.any(axis=2) | (np.abs(q_end[:, :, 2]) > pitch_limit)
    return failed, diverged, hit, warned


def _records(rng, N, P, B):
    q = rng.standard_normal((N, P, 5))
    v = rng.standard_normal((N, P, 5))
    f = rng.standard_normal((N, P, B, 3)) * rng.choice([0.0, 0.3, 0.577, 1.0], size=(N, P, B, 1))
    f[rng.random(f.shape) < 0.03] = np.nan
    q[rng.random(q.shape) < 0.01] = np.inf
    v[rng.random(v.shape) < 0.01] = -np.inf
    v[rng.random(v.shape) < 0.01] = np.nan
    q[:, :, 2] = rng.choice([0.5, 0.7, -0.7, np.nextafter(0.7, 1.0), 0.8, np.nan], size=(N, P))
    counts = (rng.integers(0, 3, (N, P, 2)) * (rng.random((N, P, 2)) < 0.1)).astype(np.int32)
    counts0 = rng.integers(0, 2, P).astype(np.int32)
    return q, v, f, counts, counts0


def test_failure_tests_are_the_plain_rule():
    rng = np.random.default_rng(7)
    for trial in range(60):
        N, P, B = (int(n) for n in rng.integers(1, 25, 3))
        q, v, f, counts, counts0 = _records(rng, N, P, B)
        if trial % 3 == 0:
            counts[:], counts0[:] = 0, 0
        # contiguous (the Python loop's step-major records) and transposed views (the compiled loop's)
        views = (q, v, f), tuple(a.transpose(1, 0, *range(2, a.ndim)).copy().transpose(1, 0, *range(2, a.ndim))
                                 for a in (q, v, f))
        want = _plain_failure_tests(q, v, f, counts, counts0, 0.7)
        for qq, vv, ff in views:
            got = failure_tests(qq, vv, ff, counts, counts0, 0.7)
            for g, w in zip(got, want):
                assert g.dtype == bool and g.shape == w.shape
                np.testing.assert_array_equal(g, w)
    # a force exactly at the threshold does not fail, one ulp above does
    f = np.zeros((1, 1, 1, 3))
    f[0, 0, 0, 0] = C.TERMINATION_FORCE
    zeros = np.zeros((1, 1, 5)), np.zeros((1, 1, 5)), np.zeros((1, 1, 1), np.int32), np.zeros(1, np.int32)
    assert not failure_tests(zeros[0], zeros[1], f, zeros[2], zeros[3], 0.7)[0][0, 0]
    f[0, 0, 0, 0] = np.nextafter(C.TERMINATION_FORCE, 2.0)
    assert failure_tests(zeros[0], zeros[1], f, zeros[2], zeros[3], 0.7)[0][0, 0]


def test_freeze_failed_is_the_plain_copy():
    rng = np.random.default_rng(3)
    P, N = 9, 12
    tr = empty_trajectory(np.zeros((P, 4)), N, (1.0, 0.1))
    for name in ("base", "base_vel", "q", "qd", "contact", "angmom", "com", "action", "tau_motor_sim",
                 "tau_spring_sim"):
        getattr(tr, name)[:] = rng.standard_normal(getattr(tr, name).shape)
    tr.fail_step[:] = [-1, 0, 3, N - 1, 5, -1, 7, 2, N - 2]
    tr.fell[[1, 2, 3, 6, 8]] = True
    tr.diverged[[4, 7]] = True
    want = {k: v.copy() for k, v in vars(tr).items() if isinstance(v, np.ndarray)}
    for i in np.flatnonzero(tr.fail_step >= 0):
        k, last = tr.fail_step[i], tr.last_real[i]
        for name in ("base", "base_vel", "q", "qd", "contact", "angmom", "com"):
            want[name][i, last + 1:] = want[name][i, last]
        for name in ("action", "tau_motor_sim", "tau_spring_sim"):
            want[name][i, k + 1:] = 0.0
    freeze_failed(tr)
    for name, w in want.items():
        np.testing.assert_array_equal(getattr(tr, name), w, err_msg=name)
