"""A problem fingerprint of an object holding a numba function compiled in this process (a cold cache, as in a
fresh clone) digests the function's Python source, not numba's compiled overloads (their IR raised KeyError)."""

import numba

from ddg_shell.checkpoint import fingerprint


class Holder:
    def __init__(self, kernel):
        self.kernel = kernel


def _twice(x):
    return 2.0 * x


def _thrice(x):
    return 3.0 * x


def test_fingerprint_of_a_freshly_compiled_numba_function():
    twice = numba.njit(cache=False)(_twice)
    before = fingerprint(part=Holder(twice))
    assert twice(1.5) == 3.0  # compiled here: the dispatcher now holds an overload with its IR
    assert fingerprint(part=Holder(twice)) == before
    assert fingerprint(part=Holder(numba.njit(cache=False)(_thrice))) != before
