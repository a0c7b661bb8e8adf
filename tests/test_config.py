"""ptdrl.config.bind: the one way a config section becomes a dataclass; the encoder precision."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from ptdrl.config import bind
from ptdrl.tuner.env import cpuinfo_has_native_bf16, encoder_bf16


@dataclass(frozen=True)
class Inner:
    rate: float
    name: str


@dataclass(frozen=True)
class Outer:
    count: int
    flag: bool
    widths: tuple[int, ...]
    limit: float | None
    inner: Inner


GOOD = {
    "count": 3,
    "flag": True,
    "widths": [4, 5],
    "limit": None,
    "inner": {"rate": 2, "name": "a"},
}


def test_bind_converts_losslessly():
    got = bind(Outer, GOOD | {"count": 1e5, "limit": 7}, "sec")
    assert got == Outer(100000, True, (4, 5), 7.0, Inner(2.0, "a"))
    assert isinstance(got.inner.rate, float) and isinstance(got.count, int)


@pytest.mark.parametrize(
    ("change", "error", "message"),
    [
        ({"bogus": 1}, ValueError, r"config 'sec': unknown keys \['bogus'\]"),
        ({"count": 2.5}, TypeError, r"'sec\.count': expected an integer, got 2\.5"),
        ({"count": True}, TypeError, r"'sec\.count': expected an integer"),
        ({"flag": "yes"}, TypeError, r"'sec\.flag': expected true/false"),
        ({"widths": "45"}, TypeError, r"'sec\.widths': expected a list"),
        ({"widths": [4, "x"]}, TypeError, r"'sec\.widths\[1\]': expected an integer"),
        ({"limit": "high"}, TypeError, r"'sec\.limit': expected a number"),
        (
            {"inner": {"rate": 1.0}},
            ValueError,
            r"'sec\.inner': unknown keys \[\], missing keys \['name'\]",
        ),
        ({"inner": {"rate": 1.0, "name": 3}}, TypeError, r"'sec\.inner\.name': expected a string"),
    ],
)
def test_bind_errors_name_section_and_key(change, error, message):
    with pytest.raises(error, match=message):
        bind(Outer, GOOD | change, "sec")


def test_bind_reports_missing_keys():
    with pytest.raises(ValueError, match=r"missing keys \['flag'\]"):
        bind(Outer, {k: v for k, v in GOOD.items() if k != "flag"}, "sec")


def test_encoder_precision_follows_native_bf16_flags():
    avx2 = "processor\t: 0\nflags\t\t: fpu sse2 avx avx2 fma\n"
    zen4 = "processor\t: 0\nflags\t\t: fpu avx2 avx512f avx512bw avx512_bf16 avx512vl\n"
    spr = "flags\t\t: avx2 avx512f amx_tile amx_bf16\n"
    assert not cpuinfo_has_native_bf16(avx2)
    assert cpuinfo_has_native_bf16(zen4) and cpuinfo_has_native_bf16(spr)
    assert not cpuinfo_has_native_bf16(
        "flags\t: avx512f avx512bw\nmodel name\t: avx512_bf16 in a name\n"
    )
    assert encoder_bf16("bf16", "cpu") and not encoder_bf16("fp32", "cpu")
    with pytest.raises(ValueError, match=r"tuner\.encoder_precision"):
        encoder_bf16("fp16", "cpu")


def test_an_unset_mandatory_value_names_the_key_and_how_to_give_it():
    """The entry points' resolution (experiments/stage_main.py): ``???`` left in the config, e.g.
    ``params=user`` without ``params.file``, is one sentence naming the key, not OmegaConf's
    traceback."""
    import sys
    from pathlib import Path

    from omegaconf import OmegaConf

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
    from stage_main import resolved

    cfg = OmegaConf.create({"params": {"file": "???", "select": None}, "x": 1})
    with pytest.raises(SystemExit, match=r"config 'params\.file' is not set: give params\.file="):
        resolved(cfg)
    assert resolved(OmegaConf.create({"x": "${y}", "y": 2})) == {"x": 2, "y": 2}
