"""The data-folder resolver: both layouts, the environment, and errors that name missing files."""

from __future__ import annotations

import pytest

from hrdanger.datasets import (
    benchmark_dir,
    data_folders,
    load_benchmark,
    load_biwi,
    load_recording,
    scene_dir,
)


def _touch(path, text="1 1 0 0 0 0 0 0\n11 1 0.4 0 0 0 0 0\n"):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)


def _full_layout(root):
    for seq in ("seq_eth", "seq_hotel"):
        _touch(root / "biwi" / seq / "obsmat.txt")
    for scene in ("zara01", "zara02", "students03"):
        _touch(root / "ucy" / scene / "obsmat.txt")
    for scene in ("eth", "hotel", "univ", "zara1", "zara2"):
        for split in ("train", "val", "test"):
            _touch(root / "eth-ucy" / scene / split / f"{scene}_{split}.txt", "0\t1\t0\t0\n")
    return root


def test_full_layout_resolves_every_part(tmp_path, monkeypatch):
    root = _full_layout(tmp_path)
    f = data_folders(root)
    assert (f.biwi, f.ucy, f.eth_ucy, f.legacy) == (
        root / "biwi",
        root / "ucy",
        root / "eth-ucy",
        False,
    )
    assert scene_dir("biwi-hotel", root) == root / "biwi" / "seq_hotel"
    assert scene_dir("ucy-students03", root) == root / "ucy" / "students03"
    assert benchmark_dir(root) == root / "eth-ucy"
    monkeypatch.setenv("HRDANGER_DATA", str(root))
    assert scene_dir("UCY-Zara01") == root / "ucy" / "zara01"
    assert data_folders().source == "HRDANGER_DATA"


def test_legacy_biwi_folder_is_the_biwi_part(tmp_path):
    for seq in ("seq_eth", "seq_hotel"):
        _touch(tmp_path / seq / "obsmat.txt")
    f = data_folders(tmp_path)
    assert f.legacy and f.biwi == tmp_path and f.ucy is None and f.eth_ucy is None
    assert scene_dir("biwi-eth", tmp_path) == tmp_path / "seq_eth"
    with pytest.raises(FileNotFoundError) as err:
        scene_dir("ucy-zara02", tmp_path)
    msg = str(err.value)
    assert str(tmp_path / "ucy" / "zara02" / "obsmat.txt") in msg and "BIWI part only" in msg
    with pytest.raises(FileNotFoundError, match=r"eth-ucy/eth/train/\*\.txt is missing"):
        benchmark_dir(tmp_path)


def test_missing_parts_and_bad_names(tmp_path, monkeypatch):
    root = _full_layout(tmp_path)
    (root / "ucy" / "zara02" / "obsmat.txt").unlink()
    with pytest.raises(FileNotFoundError, match=r"scene ucy-zara02: .*zara02/obsmat.txt"):
        load_recording("ucy-zara02", root)
    for p in (root / "eth-ucy" / "univ" / "val").glob("*.txt"):
        p.unlink()
    with pytest.raises(FileNotFoundError, match=r"benchmark scene univ: .*univ/val/\*\.txt"):
        benchmark_dir(root)
    assert benchmark_dir(root, scenes=("hotel",)) == root / "eth-ucy"
    with pytest.raises(ValueError, match="^scene must be one of biwi-eth, .*; got 'mall'"):
        scene_dir("mall", root)
    with pytest.raises(ValueError, match="^scene must be one of eth, hotel"):
        load_benchmark("zara3", "test", root)
    with pytest.raises(ValueError, match="^split must be one of train, val, test; got 'dev'"):
        load_benchmark("hotel", "dev", root)
    with pytest.raises(ValueError, match="sequence='zara01'"):
        load_biwi("zara01", root)
    monkeypatch.delenv("HRDANGER_DATA", raising=False)
    with pytest.raises(ValueError, match="HRDANGER_DATA"):
        data_folders()
    monkeypatch.setenv("HRDANGER_DATA", str(root / "nowhere"))
    with pytest.raises(FileNotFoundError, match=r"HRDANGER_DATA=.*nowhere"):
        scene_dir("biwi-hotel")


def test_real_data_folder_has_every_scene(data_root):
    # The three parts of the project's data folder (CI's HRDANGER_DATA).
    for scene in ("biwi-eth", "biwi-hotel", "ucy-zara01", "ucy-zara02", "ucy-students03"):
        assert (scene_dir(scene, data_root) / "obsmat.txt").is_file()
    assert benchmark_dir(data_root).name == "eth-ucy"
