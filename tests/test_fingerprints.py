"""Results stay bit-identical to the stored fingerprints (see tests/fingerprints.py).

A dataset that is new since the fingerprints were made (e.g. /energy/dissipated) is not
compared; every stored one must exist and match byte for byte.
"""
from __future__ import annotations

import json

import pytest

import fingerprints as F

STORED = json.load(open(F.DATA))
CASES = {name: (model, method) for name, model, method in F.cases()}


@pytest.mark.parametrize("name", sorted(STORED))
def test_results_are_bit_identical_to_the_fingerprints(name):
    model, method = CASES[name]
    got = F.fingerprint(model, method)
    want = STORED[name]
    missing = sorted(set(want) - set(got))
    assert not missing, f"{name}: datasets missing: {missing}"
    changed = sorted(k for k in want if got[k] != want[k])
    assert not changed, f"{name}: datasets changed: {changed}"
