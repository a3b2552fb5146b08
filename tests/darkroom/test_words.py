import numpy as np
import pytest

from software.darkroom import words as W


def test_bit_layout_matches_contract():
    w = W.encode(1000, 5, axis=1, station=1, valid=1)
    assert int(w) == (1 << 31) | (1 << 30) | (1 << 29) | (5 << 19) | 1000
    f = W.decode(np.uint32((1 << 29) | (1023 << 19) | 0x7FFFF))
    assert (f["ticks"], f["sensor"], f["valid"], f["axis"], f["station"]) == (0x7FFFF, 1023, 1, 0, 0)


def test_roundtrip_arrays():
    rng = np.random.default_rng(1)
    n = 1000
    fields = dict(ticks=rng.integers(0, 1 << 19, n), sensor=rng.integers(0, 1024, n),
                  axis=rng.integers(0, 2, n), station=rng.integers(0, 2, n), valid=rng.integers(0, 2, n))
    d = W.decode(W.encode(**fields))
    for k, v in fields.items():
        np.testing.assert_array_equal(d[k], v)


def test_angle_conversion():
    assert W.ticks_to_angle(W.TICKS_PER_HALF_TURN / 2) == pytest.approx(0.0, abs=1e-12)
    assert W.ticks_to_angle(W.TICKS_PER_HALF_TURN) == pytest.approx(np.pi / 2)
    a = np.linspace(-1.2, 1.2, 50)
    # one tick is pi/416667 rad: the round trip is exact to half a tick
    assert np.max(np.abs(W.ticks_to_angle(W.angle_to_ticks(a)) - a)) <= 0.5 * np.pi / W.TICKS_PER_HALF_TURN


@pytest.mark.parametrize("bad", [dict(ticks=1 << 19), dict(sensor=1024), dict(axis=2), dict(station=-1)])
def test_encode_rejects_out_of_range(bad):
    kw = dict(ticks=10, sensor=1, axis=0, station=0)
    kw.update(bad)
    with pytest.raises(ValueError, match=next(iter(bad))):
        W.encode(**kw)
