"""Property tests of the parameter layer (hypothesis): any valid parameter set round-trips through TOML and
JSON unchanged, and any single invalid value raises ParameterError naming the offending key.

The strategies are derived from the dataclass metadata of exufinger.params (ranges, choices, list
lengths, per-joint tables), plus the documented cross-field rules (centre of mass and insertion within
their segment, output interval a whole multiple of the step and not beyond t_end).
"""

import collections.abc
import dataclasses
import json
import math
import os
import typing

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import exufinger as ef
from exufinger.model.routing import resolved_export
from exufinger.params import (
    JOINTS,
    SEGMENTS,
    ParameterError,
    Params,
    from_dict,
    load_params,
    to_dict,
    to_toml,
    validate,
    with_overrides,
)

SETTINGS = settings(
    max_examples=int(os.environ.get("EXUFINGER_HYPOTHESIS_EXAMPLES", "60")),
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow],
)
"""60 examples per property by default; set EXUFINGER_HYPOTHESIS_EXAMPLES for a longer search."""
SHEAVE_OWNERS = {j: (SEGMENTS[i], SEGMENTS[i + 1]) for i, j in enumerate(JOINTS)}


def _finite(lo=None, hi=None, exclude_min=False):
    return st.floats(min_value=lo, max_value=hi, exclude_min=exclude_min, allow_nan=False, allow_infinity=False)


PAPER = ef.default_params()
TENDON_JOINTS = {t: PAPER.tendon[t].crossed() for t in PAPER.tendons}
TENDON_INSERTION = {t: PAPER.tendon[t].insertion() for t in PAPER.tendons}


def _leaves(cls, prefix=""):
    """(dotted key, dataclass field, type hint) of every leaf field of ``cls``; the named tables (tendons,
    muscles, drive tables) with the paper preset's tendons."""
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        hint = hints[f.name]
        named = typing.get_args(hint)[1] if typing.get_origin(hint) is collections.abc.Mapping else None
        if dataclasses.is_dataclass(hint):
            yield from _leaves(hint, key + ".")
        elif named is not None and dataclasses.is_dataclass(named):
            for t in PAPER.tendons:
                yield from _leaves(named, f"{key}.{t}.")
        elif f.metadata.get("rest"):  # drive.<tendon>
            for t in PAPER.tendons:
                yield f"{prefix}{t}", f, hint
        else:
            yield key, f, hint


LEAVES = list(_leaves(Params))


def _leaf_strategy(key: str, f: dataclasses.Field, hint) -> st.SearchStrategy:
    meta = f.metadata
    name = key.rsplit(".", 1)[-1]
    if name == "moment_arm":
        tendon = key.split(".")[1]
        lo, hi = meta["range"]
        return st.fixed_dictionaries({j: _finite(lo, hi) for j in TENDON_JOINTS[tendon]})
    if name == "sheave_segment":
        return st.fixed_dictionaries({j: st.sampled_from(SHEAVE_OWNERS[j]) for j in JOINTS})
    if name == "pulleys":
        return st.fixed_dictionaries({s: st.booleans() for s in SEGMENTS})
    if "choices" in meta:
        return st.sampled_from(meta["choices"])
    if meta.get("table"):  # [[t, value], ...], increasing times; values valid in every drive mode
        times = st.lists(_finite(0.0, 100.0), min_size=1, max_size=5, unique=True).map(sorted)
        return times.flatmap(lambda ts: st.lists(_finite(0.0, 1.0), min_size=len(ts), max_size=len(ts)).map(
            lambda vs: [[t, v] for t, v in zip(ts, vs)]))  # fmt: skip
    if "range" in meta:
        lo, hi = meta["range"]
        return _finite(lo, hi, exclude_min=meta.get("lo_open", False))
    if "length" in meta:
        return st.lists(_finite(), min_size=meta["length"], max_size=meta["length"])
    if hint is bool:
        return st.booleans()
    if hint is str:
        return st.text()
    raise AssertionError(f"no strategy for parameter {key} ({hint}): extend tests/test_properties.py")


def _set(data: dict, key: str, value) -> None:
    *path, last = key.split(".")
    for part in path:
        data = data.setdefault(part, {})
    data[last] = value


@st.composite
def valid_dicts(draw) -> dict:
    data: dict = {}
    for key, f, hint in LEAVES:
        _set(data, key, draw(_leaf_strategy(key, f, hint)))
    for s in SEGMENTS[1:]:
        seg = data["segment"][s]
        seg["com"] = draw(_finite(0.0, seg["length"]))
    for t, seg in TENDON_INSERTION.items():
        data["tendon"][t]["insertion_x"] = draw(_finite(0.0, min(0.05, data["segment"][seg]["length"])))
    limits = data["joint_limits"]
    for j in JOINTS:  # an end above the other, and (with the limits on) the initial angle between them
        lo = draw(_finite(-60.0, 119.0))
        hi = draw(_finite(lo + 0.5, 180.0))
        limits[j] = {"extension_deg": lo, "flexion_deg": hi}
        if limits["enabled"]:
            data["initial"][f"{j}_deg"] = draw(_finite(lo, min(hi, 120.0)))
    for m in data["muscle"].values():  # the fibres have a length at any initial posture (arms <= 3 cm, <= 180 deg)
        m["length_at_zero_posture"] = draw(_finite(0.4, 1.0))
        m["tendon_slack_length"] = draw(_finite(0.0, m["length_at_zero_posture"] - 0.3))
    stim = data["stimulation"]
    stim["threshold_mA"] = draw(_finite(0.0, 50.0))
    stim["saturation_mA"] = draw(_finite(stim["threshold_mA"] + 0.1, 100.0))
    sim = data["simulation"]
    shortest = max(1e-5, sim["step"])
    k_min = math.ceil(shortest / sim["step"] - 1e-9)  # the shortest output interval, in steps
    sim["t_end"] = draw(_finite(min(100.0, k_min * sim["step"] * (1 + 1e-9)), 100.0))
    k = draw(st.integers(k_min, max(k_min, math.floor(min(1.0, sim["t_end"]) / sim["step"] + 1e-9))))
    sim["output_interval"] = k * sim["step"]
    assume(1e-5 <= sim["output_interval"] <= min(1.0, sim["t_end"]))
    return data


@SETTINGS
@given(valid_dicts())
def test_valid_parameters_round_trip_through_toml_and_json(tmp_path_factory, data):
    params = from_dict(data)
    assert validate(params) == []
    folder = tmp_path_factory.mktemp("roundtrip")
    toml_file = folder / "p.toml"
    toml_file.write_text(to_toml(params), encoding="utf-8")
    assert load_params(toml_file) == params
    json_file = folder / "p.json"
    json_file.write_text(json.dumps(to_dict(params)), encoding="utf-8")
    assert load_params(json_file) == params
    export = folder / "export.json"
    export.write_text(json.dumps(resolved_export(params)), encoding="utf-8")
    assert load_params(export) == params
    assert from_dict(json.loads(json.dumps(to_dict(params)))) == params


NUMBERS = [(key, f) for key, f, _ in LEAVES if "range" in f.metadata and key.rsplit(".", 1)[-1] != "moment_arm"]
CHOICES = [(key, f) for key, f, _ in LEAVES if "choices" in f.metadata]
LISTS = [(key, f) for key, f, _ in LEAVES if "length" in f.metadata]
BOOLS = [key for key, _, hint in LEAVES if hint is bool]
STRINGS = [key for key, f, hint in LEAVES if hint is str and "choices" not in f.metadata]
ARMS = [f"tendon.{t}.moment_arm.{j}" for t, crossed in TENDON_JOINTS.items() for j in crossed]
NOT_A_NUMBER = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=5),
    st.lists(st.floats(), max_size=2),
    st.just(math.nan),
    st.just(math.inf),
    st.just(-math.inf),
    st.just(10**400),
)


def _outside(lo: float, hi: float, lo_open: bool) -> st.SearchStrategy:
    below = _finite(hi=lo) if lo_open else _finite(hi=lo).filter(lambda v: v < lo)
    return st.one_of(below, _finite(lo=hi).filter(lambda v: v > hi))


@st.composite
def invalid_override(draw) -> tuple[str, object]:
    """One dotted key and a value it must not take."""
    kind = draw(st.sampled_from(["number", "arm", "choice", "list", "bool", "string", "table", "drive"]))
    if kind == "drive":
        key = draw(st.sampled_from([f"drive.{t}" for t in PAPER.tendons]))
        return key, draw(
            st.one_of(
                st.just([]),
                st.just([[1.0, 0.0], [1.0, 0.5]]),  # times not increasing
                st.just([[0.5, 0.0], [0.2, 0.5]]),
                st.just([[-1.0, 0.0]]),  # before t = 0
                st.lists(st.one_of(NOT_A_NUMBER, st.lists(_finite(), min_size=3, max_size=3)), min_size=1, max_size=3),
                st.tuples(_finite(0.0, 1.0), NOT_A_NUMBER.filter(lambda v: not isinstance(v, list))).map(
                    lambda tv: [[tv[0], tv[1]]]
                ),
                _finite(),
                st.text(),
            )
        )
    if kind == "number":
        key, f = draw(st.sampled_from(NUMBERS))
        lo, hi = f.metadata["range"]
        return key, draw(st.one_of(_outside(lo, hi, f.metadata.get("lo_open", False)), NOT_A_NUMBER))
    if kind == "arm":
        return draw(st.sampled_from(ARMS)), draw(st.one_of(_outside(0.001, 0.03, False), NOT_A_NUMBER))
    if kind == "choice":
        key, f = draw(st.sampled_from(CHOICES))
        return key, draw(
            st.one_of(st.text().filter(lambda v: v not in f.metadata["choices"]), st.integers(), st.none())
        )
    if kind == "list":
        key, f = draw(st.sampled_from(LISTS))
        n = f.metadata["length"]
        wrong_length = st.lists(_finite(), max_size=6).filter(lambda v: len(v) != n)
        bad_entry = st.tuples(st.integers(0, n - 1), NOT_A_NUMBER.filter(lambda v: not isinstance(v, list))).map(
            lambda iv: [0.0] * iv[0] + [iv[1]] + [0.0] * (n - iv[0] - 1)
        )
        return key, draw(st.one_of(wrong_length, bad_entry, _finite(), st.text()))
    if kind == "bool":
        keys = BOOLS + [f"routing.pulleys.{s}" for s in SEGMENTS]
        return draw(st.sampled_from(keys)), draw(st.one_of(st.integers(), st.text(), st.none(), _finite()))
    if kind == "string":
        return draw(st.sampled_from(STRINGS)), draw(st.one_of(st.integers(), _finite(), st.none(), st.booleans()))
    joint = draw(st.sampled_from(JOINTS))
    return f"routing.sheave_segment.{joint}", draw(st.text().filter(lambda v: v not in SHEAVE_OWNERS[joint]))


@SETTINGS
@given(valid_dicts(), invalid_override())
def test_any_invalid_value_raises_a_named_parameter_error(data, override):
    key, value = override
    params = from_dict(data)
    with pytest.raises(ParameterError) as info:
        with_overrides(params, {key: value})
    assert any(key in p for p in info.value.problems), (key, value, info.value.problems)


@SETTINGS
@given(valid_dicts(), st.sampled_from([k for k, _, _ in LEAVES]), st.from_regex(r"[a-z_]{1,8}", fullmatch=True))
def test_unknown_keys_raise_a_named_parameter_error(data, key, suffix):
    params = from_dict(data)
    bad = key.rsplit(".", 1)[0] + "." + suffix if "." in key else suffix
    assume(bad not in {k for k, _, _ in LEAVES} and not any(k.startswith(bad + ".") for k, _, _ in LEAVES))
    with pytest.raises(ParameterError) as info:
        with_overrides(params, {bad: 1.0})
    assert bad in str(info.value)


@settings(max_examples=300, deadline=None)
@given(
    points=st.lists(
        st.tuples(st.sampled_from([0.0, 0.5, 1.0, 2.0]) | st.floats(-1e3, 1e3), st.floats(-1e6, 1e6)),
        min_size=1,
        max_size=8,
    ),
    queries=st.lists(st.sampled_from([0.0, 0.5, 1.0, 2.0]) | st.floats(-2e3, 2e3) | st.just(math.nan), max_size=10),
)
def test_drive_table_interpolation_is_numpys(points, queries):
    """exufinger.model.build.interpolate (the drive tables' per-sample path) gives np.interp's value bit for bit:
    between and at the points, outside them, at steps (equal times) and for nan."""
    import numpy as np

    from exufinger.model.build import interpolate

    points.sort(key=lambda p: p[0])
    times, values = [p[0] for p in points], [p[1] for p in points]
    for t in queries + times:
        expected = float(np.interp(t, np.array(times), np.array(values)))
        got = interpolate(times, values, t)
        assert got == expected or (math.isnan(got) and math.isnan(expected)), (times, values, t)
