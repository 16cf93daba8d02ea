"""Fitted model parameters on disk: ``models.npz`` + ``summary.json`` (written by ``hrnav fit``).

The project commits the fitted files once, in ``data/models/`` at the top of the repository
(where ``hrnav fit``, :mod:`hrdanger.datasets.fit`, writes them; ``data/README.md``). The
package reaches them through its ``hrdanger/data`` link to ``../data`` and ships them as package
data, so that ``hd.load_models()`` finds them in an editable install, a normal (wheel) install
and a source checkout alike, with no dataset present. A test checks that a refit from the data
reproduces them.

``models.npz`` holds plain arrays: ``sm_paper.<field>`` and ``sm_calibrated.<field>`` for the
``StochasticModel`` fields, ``sm_timed.sigma_v`` (the calibrated SM's speed spread, which makes
it the ``TimedStochasticModel`` ``sm_timed``), ``gmm_<C>.weights|means|covs`` for each class
``C`` of :data:`CLASS_NAMES`, and ``counts`` (paths per class, same order).

Beside the paper's set (trained on BIWI ETH), ``data/models/eth-ucy/<scene>/`` holds one set per
scene of the ETH/UCY leave-one-out benchmark, fitted on the other four scenes
(``load_models(split="hotel")``: the models that never saw Hotel). The combined
GMM (method §3) and GMR (method §4) are rebuilt from these by ``hd.combine_gmms`` /
``hd.combine_gmrs``, so they can never disagree with the class models.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from importlib import resources
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from hrdanger.models import (
    GMM,
    GMR,
    StochasticModel,
    TimedStochasticModel,
    combine_gmms,
    combine_gmrs,
)

__all__ = [
    "BENCHMARK_MODELS_DIR",
    "BENCHMARK_SPLITS",
    "CLASS_NAMES",
    "MODEL_FILES",
    "load_models",
    "load_summary",
    "package_models_dir",
    "save_models",
]

#: The path classes of method §9, straight, rightward and leftward, in the order of the model
#: files (and of the labels of :func:`hrdanger.datasets.preprocess.classify_paths`).
CLASS_NAMES = ("S", "R", "L")
MODEL_FILES = ("models.npz", "summary.json")
#: The leave-one-out splits with committed models: the benchmark's test scenes.
BENCHMARK_SPLITS = ("eth", "hotel", "univ", "zara1", "zara2")
#: Where ``hrnav fit --benchmark eth-ucy`` writes them, relative to the working directory (the
#: repository root: the committed copy).
BENCHMARK_MODELS_DIR = "data/models/eth-ucy"
_SM_FIELDS = ("v_ln", "dt", "sigma2_lt", "var_min", "sigma2_v0")


def package_models_dir() -> Path:
    """``hrdanger/data/models`` inside the installed package (in a checkout, the link to the
    top-level ``data/models``)."""
    return Path(str(resources.files("hrdanger") / "data" / "models"))


def _sm_arrays(prefix: str, sm: StochasticModel) -> dict[str, np.ndarray]:
    return {f"{prefix}.{f}": np.asarray(getattr(sm, f), dtype=np.float64) for f in _SM_FIELDS}


def save_models(
    out_dir: str | os.PathLike,
    *,
    sm_paper: StochasticModel,
    sm_calibrated: StochasticModel,
    class_gmms: dict[str, GMM],
    counts: dict[str, int],
    summary: dict,
    sigma_v: float = 0.0,
) -> list[Path]:
    """Write ``models.npz`` and ``summary.json`` into ``out_dir`` (created if needed).

    ``sigma_v`` is the calibrated SM's speed spread (``sm_timed``).

    The ``.npz`` is written with a fixed timestamp so that an unchanged fit gives identical
    bytes (and no spurious diff in git).

    Returns:
      The two paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {**_sm_arrays("sm_paper", sm_paper), **_sm_arrays("sm_calibrated", sm_calibrated)}
    arrays["sm_timed.sigma_v"] = np.asarray(sigma_v, dtype=np.float64)
    for c in CLASS_NAMES:
        g = class_gmms[c]
        arrays[f"gmm_{c}.weights"] = np.asarray(g.weights, np.float64)
        arrays[f"gmm_{c}.means"] = np.asarray(g.means, np.float64)
        arrays[f"gmm_{c}.covs"] = np.asarray(g.covs, np.float64)
    arrays["counts"] = np.asarray([counts[c] for c in CLASS_NAMES], np.int64)
    npz = out / "models.npz"
    with zipfile.ZipFile(npz, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, arrays[name], allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(2020, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            zf.writestr(info, buf.getvalue())
    js = out / "summary.json"
    js.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    return [npz, js]


def _models_dir(path: str | os.PathLike | None, split: str | None = None) -> Path:
    if split is not None:
        if split not in BENCHMARK_SPLITS:
            raise ValueError(f"split must be one of {', '.join(BENCHMARK_SPLITS)}; got {split!r}")
        if path is not None:
            raise ValueError("pass either path or split, not both")
        p = package_models_dir() / "eth-ucy" / split
    else:
        p = package_models_dir() if path is None else Path(path)
    if not (p / "models.npz").is_file():
        raise FileNotFoundError(
            f"no fitted models in {str(p)!r} (models.npz missing); run `hrnav fit`"
        )
    return p


def load_models(path: str | os.PathLike | None = None, *, split: str | None = None) -> dict:
    """The fitted models as engine objects.

    Args:
      path: a folder written by :func:`save_models`; ``None``: the package's committed copy.
      split: a scene of the ETH/UCY leave-one-out benchmark (``"eth"``, ``"hotel"``, ``"univ"``,
        ``"zara1"``, ``"zara2"``): the committed models fitted on the other four scenes, which
        never saw this one. ``None``: the paper's set, fitted on BIWI ETH.

    Returns:
      ``{"sm_paper", "sm_calibrated"}``: ``StochasticModel``; ``"gmm_S"``, ``"gmm_R"``,
      ``"gmm_L"``: class ``GMM``; ``"gmr_S"``, ...: their ``GMR``; ``"gmm"``: the combined GMM
      (``combine_gmms`` with the class path counts); ``"gmr"``: the class-weighted
      ``MixtureGMR`` (``combine_gmrs``); ``"sm_timed"``: the calibrated SM with its speed spread
      (``TimedStochasticModel``).
    """
    with np.load(_models_dir(path, split) / "models.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}

    def sm(prefix: str) -> StochasticModel:
        return StochasticModel(**{f: float(arrays[f"{prefix}.{f}"]) for f in _SM_FIELDS})

    models: dict = {"sm_paper": sm("sm_paper"), "sm_calibrated": sm("sm_calibrated")}
    sigma_v = float(arrays["sm_timed.sigma_v"]) if "sm_timed.sigma_v" in arrays else 0.0
    models["sm_timed"] = TimedStochasticModel(models["sm_calibrated"], sigma_v)
    gmms = []
    for c in CLASS_NAMES:
        g = GMM(
            weights=jnp.asarray(arrays[f"gmm_{c}.weights"]),
            means=jnp.asarray(arrays[f"gmm_{c}.means"]),
            covs=jnp.asarray(arrays[f"gmm_{c}.covs"]),
        )
        gmms.append(g)
        models[f"gmm_{c}"] = g
        models[f"gmr_{c}"] = GMR(g)
    counts = arrays["counts"].astype(float)
    models["gmm"] = combine_gmms(gmms, counts)
    models["gmr"] = combine_gmrs([GMR(g) for g in gmms], counts)
    return models


def load_summary(path: str | os.PathLike | None = None, *, split: str | None = None) -> dict:
    """The fit's JSON summary (BIC curves, class counts, calibration figures); ``path`` and
    ``split`` as for :func:`load_models`."""
    return json.loads((_models_dir(path, split) / "summary.json").read_text())
