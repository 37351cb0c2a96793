

def test_a_task_unreachable_from_another_is_never_chained_after_it():
    # two tasks 1 m from the robot but with no way between them (inf), no time preference (λ = 1):
    # one robot takes one of them; a second robot, farther away, takes the other
    between = np.array([[0.0, np.inf], [np.inf, 0.0]])
    res = cbba(np.ones(2), [[1.0, 1.0], [5.0, 5.0]], between, [1.0, 1.0], np.zeros((2, 2)), lam=1.0, tau_s=10.0)
    assert res.paths == [[0], [1]] and res.converged
