"""Fixtures of the rover_model tests."""

import pytest

from rover_model import contact_kernel


@pytest.fixture(params=["compiled", "reference"])
def solve_path(request, monkeypatch):
    """The exact-contact implementation behind ``solve_posture``/``solve_posture_batch``: the compiled kernel
    (:mod:`rover_model.contact_kernel`, which must be available) or the numpy reference."""
    if request.param == "reference":
        monkeypatch.setattr(contact_kernel, "compiled", lambda: None)
    else:
        assert contact_kernel.compiled() is not None, "the compiled exact-contact kernel did not build"
    return request.param
