"""The kernels' disk caches are dropped when any source they compile from changes (numba
itself only notices a change of a function's own file)."""
from __future__ import annotations

import mbsim.kernels as K


def test_a_changed_source_removes_the_caches(tmp_path, monkeypatch):
    kernels, elements = tmp_path / "kernels", tmp_path / "elements"
    for d in (kernels, elements):
        (d / "__pycache__").mkdir(parents=True)
    (kernels / "hwp.py").write_text("x = 1\n")
    (elements / "slider.py").write_text("y = 1\n")
    monkeypatch.setattr(K, "SOURCES", (str(kernels), str(elements)))
    monkeypatch.setattr(K, "STAMP", str(kernels / "__pycache__" / "stamp"))

    def caches():
        for d in (kernels, elements):
            (d / "__pycache__" / "f-1.py311.nbi").write_text("")
            (d / "__pycache__" / "f-1.py311.1.nbc").write_text("")

    caches()
    assert K.fresh_caches()  # no stamp yet: whatever is cached is of unknown sources
    assert not list(tmp_path.rglob("*.nb?"))
    caches()
    assert not K.fresh_caches() and len(list(tmp_path.rglob("*.nb?"))) == 4  # unchanged
    (elements / "slider.py").write_text("y = 2\n")  # an element's terms change
    assert K.fresh_caches()
    assert not list(tmp_path.rglob("*.nb?"))
