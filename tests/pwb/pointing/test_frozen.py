"""pwb.pointing.frozen.fast_init: the same instances as the dataclass' own __init__."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
import pytest

from pwb.pointing.frozen import fast_init
from pwb.pointing.observations import SideArm
from pwb.pointing.ray import PointingRay


@dataclass(frozen=True)
class _Plain:
    a: int
    b: str = "x"
    c: float = float("nan")
    d: np.ndarray | None = field(default=None, repr=False)


_Fast = fast_init(dataclass(frozen=True)(type("_Fast", (), {
    "__annotations__": dict(_Plain.__annotations__), "b": "x", "c": float("nan"),
    "d": field(default=None, repr=False)})))


def test_same_fields_defaults_and_behaviour():
    arr = np.arange(3.0)
    for args, kw in (((1,), {}), ((1, "y"), {"d": arr}), ((), {"a": 2, "c": 0.5})):
        ref, got = _Plain(*args, **kw), _Fast(*args, **kw)
        assert list(got.__dict__) == list(ref.__dict__)
        for k, v in ref.__dict__.items():
            assert got.__dict__[k] is v or (v != v and got.__dict__[k] != got.__dict__[k])
        assert repr(got).replace("_Fast", "_Plain") == repr(ref)
    with pytest.raises(dataclasses.FrozenInstanceError):
        _Fast(1).a = 2
    with pytest.raises(TypeError):
        _Fast()  # a required field missing
    with pytest.raises(TypeError):
        _Fast(1, "y", 0.5, None, 7)  # one too many
    assert dataclasses.replace(_Fast(1), b="z").b == "z"
    assert _Fast(1, "y", 0.5) == _Fast(1, "y", 0.5)
    assert hash(_Fast(1, "y", 0.5)) == hash(_Fast(1, "y", 0.5))


def test_pipeline_classes_use_it():
    r = PointingRay(True, "", 1.0, np.zeros(3), np.ones(3), np.ones(3), None, 0.2, 0.01,
                    "shadow_origin", 3)
    assert r.elbow_world is None and r.arm_id == 3 and r.ok
    s = SideArm(np.zeros(2), np.ones(2))
    assert s.crossing_t is None and s.axis_dir_img is None
    assert PointingRay.__init__.__qualname__ == "PointingRay.__init__"


def test_refuses_what_it_does_not_cover():
    @dataclass(frozen=True)
    class WithPost:
        a: int

        def __post_init__(self):
            pass

    @dataclass(frozen=True)
    class WithFactory:
        a: list = field(default_factory=list)

    for cls in (WithPost, WithFactory):
        with pytest.raises(TypeError):
            fast_init(cls)
    with pytest.raises(TypeError):
        fast_init(int)
