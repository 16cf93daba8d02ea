"""Where the pedestrian data lies: one resolver for every command, scene and test.

The datasets are never part of the repository. The user names one folder, ``data_dir`` (an
argument, ``--data-dir`` on the command line) or the ``HRDANGER_DATA`` environment variable,
that holds up to three parts:

- ``biwi/``: the BIWI Walking Pedestrians sequences ``seq_eth/`` and ``seq_hotel/``;
- ``ucy/``: the UCY scenes ``zara01/``, ``zara02/``, ``students03/`` in the BIWI layout
  (``obsmat.txt``, ``H.txt``, ``reference.png``, ...);
- ``eth-ucy/``: the leave-one-out benchmark files, ``<scene>/{train,val,test}/*.txt``.

A folder that holds ``seq_eth/`` or ``seq_hotel/`` directly (the first layout of the project)
is read as the ``biwi/`` part alone; the UCY scenes and the benchmark are then unavailable, and
asking for them raises an error naming the missing files.

Scene names (the command line's ``--scene``): ``biwi-eth``, ``biwi-hotel``, ``ucy-zara01``,
``ucy-zara02``, ``ucy-students03``; the benchmark's scenes: ``eth``, ``hotel``, ``univ``,
``zara1``, ``zara2``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

__all__ = [
    "BENCHMARK_SCENES",
    "BENCHMARK_SPLITS",
    "DATASET_SCENES",
    "DataFolders",
    "benchmark_dir",
    "data_dir",
    "data_folders",
    "scene_dir",
]

#: Dataset scene name -> (part of the data folder, sub-folder of that part).
DATASET_SCENES: dict[str, tuple[str, str]] = {
    "biwi-eth": ("biwi", "seq_eth"),
    "biwi-hotel": ("biwi", "seq_hotel"),
    "ucy-zara01": ("ucy", "zara01"),
    "ucy-zara02": ("ucy", "zara02"),
    "ucy-students03": ("ucy", "students03"),
}

#: The five scenes of the ETH/UCY leave-one-out benchmark, in the published tables' order.
BENCHMARK_SCENES = ("eth", "hotel", "univ", "zara1", "zara2")

#: The benchmark's splits of each scene's folder.
BENCHMARK_SPLITS = ("train", "val", "test")

_BIWI_LEGACY = ("seq_eth", "seq_hotel")


def data_dir(path: str | os.PathLike | None = None) -> Path:
    """The data folder the user named: ``path`` if given, else ``$HRDANGER_DATA``.

    Args:
      path: a folder (see the module docstring for what it holds); ``None`` or ``""`` to use the
        environment.

    Returns:
      The folder as a ``Path`` (it exists).

    Raises:
      ValueError: no path was given and ``HRDANGER_DATA`` is unset or empty.
      FileNotFoundError: the folder does not exist.
    """
    return _named_folder(path)[0]


def _named_folder(path: str | os.PathLike | None) -> tuple[Path, str]:
    source = "data_dir"
    if path is None or str(path) == "":
        env = os.environ.get("HRDANGER_DATA", "")
        if not env:
            raise ValueError(
                "no data folder: pass data_dir=... (or --data-dir on the command line) or set "
                "HRDANGER_DATA to the folder holding biwi/, ucy/ and eth-ucy/"
            )
        path, source = env, "HRDANGER_DATA"
    p = Path(path).expanduser()
    if not p.is_dir():
        raise FileNotFoundError(f"data folder {source}={str(path)!r} does not exist")
    return p, source


@dataclass(frozen=True)
class DataFolders:
    """The parts of a data folder, each ``None`` where the folder lacks it.

    Attributes:
      root: the folder the user named.
      source: how it was named, ``"data_dir"`` or ``"HRDANGER_DATA"`` (for error messages).
      biwi: the folder holding ``seq_eth/`` and ``seq_hotel/`` (``root/biwi``, or ``root``
        itself in the first layout).
      ucy: ``root/ucy``.
      eth_ucy: ``root/eth-ucy``.
      legacy: ``root`` is a BIWI folder (it holds ``seq_eth/`` or ``seq_hotel/`` directly).
    """

    root: Path
    source: str
    biwi: Path | None
    ucy: Path | None
    eth_ucy: Path | None
    legacy: bool

    def describe(self) -> str:
        """``HRDANGER_DATA='/x'`` (or ``data_dir='/x'``), as error messages name it."""
        return f"{self.source}={str(self.root)!r}"

    def _missing(self, what: str, missing: Path) -> str:
        note = (
            " (it holds seq_eth/ and seq_hotel/ directly, the BIWI part only: name the folder "
            "holding biwi/, ucy/ and eth-ucy/ to use the UCY scenes and the benchmark)"
            if self.legacy
            else ""
        )
        return f"{what}: {missing} is missing; {self.describe()}{note}"


def data_folders(path: str | os.PathLike | None = None) -> DataFolders:
    """Resolve the data folder (``path``, else ``$HRDANGER_DATA``) into its parts.

    Raises:
      ValueError: no folder was named.
      FileNotFoundError: the named folder does not exist.
    """
    root, source = _named_folder(path)
    legacy = any((root / s).is_dir() for s in _BIWI_LEGACY) and not (root / "biwi").is_dir()
    biwi = root if legacy else (root / "biwi" if (root / "biwi").is_dir() else None)
    ucy = root / "ucy" if (root / "ucy").is_dir() else None
    eth_ucy = root / "eth-ucy" if (root / "eth-ucy").is_dir() else None
    return DataFolders(root, source, biwi, ucy, eth_ucy, legacy)


def scene_dir(scene: str, data_dir: str | os.PathLike | None = None) -> Path:
    """The folder of one dataset scene (it holds that scene's ``obsmat.txt``).

    Args:
      scene: one of ``DATASET_SCENES`` (``"biwi-hotel"``, ``"ucy-zara01"``, ...).
      data_dir: the data folder; ``None`` uses ``HRDANGER_DATA``.

    Raises:
      ValueError: unknown scene, or no data folder named.
      FileNotFoundError: the scene's ``obsmat.txt`` is missing (the message names the file).
    """
    key = str(scene).lower()
    if key not in DATASET_SCENES:
        raise ValueError(f"scene must be one of {', '.join(DATASET_SCENES)}; got {scene!r}")
    folders = data_folders(data_dir)
    part, sub = DATASET_SCENES[key]
    base = getattr(folders, part)
    path = (base if base is not None else folders.root / part) / sub
    if not (path / "obsmat.txt").is_file():
        raise FileNotFoundError(folders._missing(f"scene {key}", path / "obsmat.txt"))
    return path


def benchmark_dir(
    data_dir: str | os.PathLike | None = None, scenes: tuple[str, ...] = BENCHMARK_SCENES
) -> Path:
    """The ETH/UCY benchmark folder (``eth-ucy/``), checked to hold ``scenes``' three splits.

    Raises:
      ValueError: no data folder named, or an unknown scene.
      FileNotFoundError: a scene's split folder is missing or holds no ``.txt`` file (the
        message names it).
    """
    for s in scenes:
        if s not in BENCHMARK_SCENES:
            raise ValueError(f"scene must be one of {', '.join(BENCHMARK_SCENES)}; got {s!r}")
    folders = data_folders(data_dir)
    base = folders.eth_ucy if folders.eth_ucy is not None else folders.root / "eth-ucy"
    for s in scenes:
        for split in BENCHMARK_SPLITS:
            d = base / s / split
            if not d.is_dir() or not any(d.glob("*.txt")):
                raise FileNotFoundError(folders._missing(f"benchmark scene {s}", d / "*.txt"))
    return base
