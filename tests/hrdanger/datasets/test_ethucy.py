"""The ETH/UCY benchmark files: round trips, errors naming file and line, and the real files
checked against the recordings they were cut from (BIWI and UCY, read by the other loader)."""

from __future__ import annotations

import numpy as np
import pytest

from hrdanger.datasets import (
    BiwiFormatError,
    load_benchmark,
    load_biwi,
    load_recording,
    read_benchmark_file,
)
from hrdanger.datasets.ethucy import BENCHMARK_PERIOD


def _write(path, rows):
    path.write_text("".join("\t".join(f"{v}" for v in r) + "\n" for r in rows))
    return path


def test_round_trip(tmp_path):
    rows = [(100 + 10 * i, 4.0, 0.5 * i, -1.0) for i in range(5)]
    rows += [(120 + 10 * i, 2.0, 1.0, 0.4 * i) for i in range(3)]
    rows.sort()
    f = read_benchmark_file(_write(tmp_path / "scene_train.txt", rows))
    assert f.name == "scene_train" and f.rows.shape == (8, 4)
    np.testing.assert_array_equal(f.rows, np.asarray(rows))
    assert sorted(f.tracks) == [2, 4]
    np.testing.assert_array_equal(f.tracks[4].frame, 100 + 10 * np.arange(5))
    np.testing.assert_allclose(f.tracks[4].t, BENCHMARK_PERIOD * np.arange(5), atol=1e-12)
    np.testing.assert_allclose(f.tracks[2].t, [0.8, 1.2, 1.6], atol=1e-12)
    np.testing.assert_allclose(f.tracks[2].xy, np.c_[np.ones(3), 0.4 * np.arange(3)])


@pytest.mark.parametrize(
    ("bad", "needle"),
    [
        ("10\t1\t0.5\n", "expected 4 numbers, found 3"),
        ("10\t1\tx\t0\n", "not a number"),
        ("10\t1\tinf\t0\n", "NaN or infinite"),
        ("15\t1\t0.5\t0\n", "frame 15 is not a multiple of 10"),
        ("0\t1\t9\t9\n", "pedestrian 1 annotated twice in frame 0"),
    ],
)
def test_errors_name_file_and_line(tmp_path, bad, needle):
    path = tmp_path / "f.txt"
    path.write_text("0\t1\t0\t0\n\n20\t1\t1\t0\n" + bad + "30\t1\t2\t0\n")
    with pytest.raises(BiwiFormatError) as err:
        read_benchmark_file(path)
    msg = str(err.value)
    assert f"{path}, line 4: " in msg and needle in msg, msg


# ---- the real files ----------------------------------------------------------------------


def test_real_splits(ethucy_dir):
    counts = {}
    for scene in ("eth", "hotel", "univ", "zara1", "zara2"):
        test = load_benchmark(scene, "test", ethucy_dir.parent)
        train = load_benchmark(scene, "train", ethucy_dir.parent)
        val = load_benchmark(scene, "val", ethucy_dir.parent)
        counts[scene] = [f.name for f in test]
        # Leave-one-out: no training or validation file comes from the test scene's recordings.
        stems = {f.name.removesuffix("_train") for f in train}
        assert stems == {f.name.removesuffix("_val") for f in val}
        assert not stems & set(counts[scene])
        for f in test + train + val:
            for tr in f.tracks.values():
                np.testing.assert_array_equal(np.diff(tr.frame), 10)  # no gaps in any track
    assert counts == {
        "eth": ["biwi_eth"],
        "hotel": ["biwi_hotel"],
        "univ": ["students001", "students003"],
        "zara1": ["crowds_zara01"],
        "zara2": ["crowds_zara02"],
    }


def test_real_hotel_is_the_biwi_annotation(data_root, ethucy_dir):
    # The benchmark's Hotel file holds the same pedestrians at the same frames (shifted by one
    # frame) as BIWI's obsmat.txt, on a slightly different annotation (within 0.11 m).
    hotel = load_biwi("hotel", data_root)
    (bench,) = load_benchmark("hotel", "test", data_root)
    assert len(bench.rows) == len(hotel.obsmat) - 1
    key = {(int(r[0]) - 1, int(r[1])): r[[2, 4]] for r in hotel.obsmat}
    d = np.array([np.abs(key[int(r[0]), int(r[1])] - r[2:]).max() for r in bench.rows])
    assert d.max() < 0.11 and np.median(d) < 0.06


def test_real_eth_is_biwi_eth_every_ten_frames_of_15_fps(data_root, ethucy_dir):
    # The benchmark's ETH positions are BIWI ETH's linearly interpolated at every 10th frame of
    # its 15 fps video (to the file's 2 decimals): 0.667 s apart, counted as 0.4 s.
    eth = load_biwi("eth", data_root)
    assert eth.fps == 15.0
    (bench,) = load_benchmark("eth", "test", data_root)
    err = []
    for pid, tr in bench.tracks.items():
        ref = eth.tracks[pid]
        inside = (tr.frame >= ref.frame[0]) & (tr.frame <= ref.frame[-1])
        x = np.interp(tr.frame[inside], ref.frame, ref.xy[:, 0])
        y = np.interp(tr.frame[inside], ref.frame, ref.xy[:, 1])
        err.append(np.abs(np.c_[x, y] - tr.xy[inside]).ravel())
    assert np.concatenate(err).max() <= 0.005 + 1e-9
    dt_real = 10 / eth.fps
    assert dt_real == pytest.approx(BENCHMARK_PERIOD * 5 / 3)


def test_real_ucy_scenes_match_in_speed(data_root, ethucy_dir):
    # Different world frames, the same people: the UCY recordings and the benchmark files have
    # the same number of pedestrians and the same median walking speed to 3 %.
    def median_speed(tracks):
        v = [np.hypot(*np.diff(t.xy, axis=0).T) / np.diff(t.t) for t in tracks.values()]
        return np.median(np.concatenate(v))

    for scene, (bench_scene, stem) in {
        "ucy-zara01": ("zara1", "crowds_zara01"),
        "ucy-zara02": ("zara2", "crowds_zara02"),
    }.items():
        rec = load_recording(scene, data_root)
        (f,) = [f for f in load_benchmark(bench_scene, "test", data_root) if f.name == stem]
        assert len(rec.tracks) == len(f.tracks)
        assert median_speed(rec.tracks) == pytest.approx(median_speed(f.tracks), rel=0.03)
