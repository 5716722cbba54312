"""The schema module: docs/formats.md is written from it, and its checks do what it says."""

from __future__ import annotations

from pathlib import Path

import pytest

from pwb import schema
from pwb.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def test_docs_formats_is_up_to_date():
    """Run `python scripts/gen_formats.py` after changing pwb/schema.py."""
    assert (ROOT / "docs" / "formats.md").read_text() == schema.markdown() + "\n"


T = schema.Table({"n": schema.Key("int", "a count", True, lo=1, hi=9),
                  "v": schema.Key("vec", "a vector", n=2, lo=-1, hi=1),
                  "sub": schema.Key("table", "a table", sub=schema.Table({
                      "flag": schema.Key("bool", "a flag")}))})


@pytest.mark.parametrize("data,field,problem", [
    ({}, "n", "is missing"),
    ({"n": True}, "n", "must be an integer"),
    ({"n": 2.5}, "n", "whole number"),
    ({"n": 10}, "n", "must lie in"),
    ({"n": 1, "v": [0, float("nan")]}, "v", "finite"),
    ({"n": 1, "v": [0]}, "v", "list of 2"),
    ({"n": 1, "sub": {"flg": True}}, "[sub].flg", "did you mean `[sub].flag`"),
    ({"n": 1, "sub": {"flag": 1}}, "[sub].flag", "true or false"),
    ({"nn": 1}, "nn", "did you mean `n`"),
    ({"n": 1, "zzz": 1}, "zzz", "known keys here"),
])
def test_check_names_field_and_problem(data, field, problem):
    with pytest.raises(ConfigError) as e:
        schema.check(data, T, "f.toml")
    assert e.value.field == field and problem in str(e.value)


def test_check_accepts_good_data():
    schema.check({"n": 3, "v": [0.5, -1], "sub": {"flag": False}}, T, "f.toml")
    schema.check({"n": 3.0}, T, "f.toml")  # a whole number written as a float is whole


def test_the_shipped_files_pass_their_schema():
    from pwb.rig import load_rig
    from twin.scenario import load_scenario

    for rig in (ROOT / "scenes" / "rigs").glob("*.toml"):
        load_rig(rig)
    for sc in (ROOT / "scenes" / "scenarios").glob("*.toml"):
        load_scenario(sc)
