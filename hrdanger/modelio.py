"""Fitted model parameters on disk: ``models.npz`` + ``summary.json`` (written by ``hrnav fit``).

The project commits the fitted files once, in ``data/models/`` at the top of the repository
(where ``hrnav fit``, :mod:`hrdanger.datasets.fit`, writes them; ``data/README.md``). The
package reaches them through its ``hrdanger/data`` link to ``../data`` and ships them as package
data, so that ``hd.load_models()`` finds them in an editable install, a normal (wheel) install
and a source checkout alike, with no dataset present. A test checks that a refit from the data
reproduces them.

``models.npz`` holds plain arrays: ``sm_paper.<field>`` and ``sm_calibrated.<field>`` for the
``StochasticModel`` fields, ``gmm_<C>.weights|means|covs`` for each class ``C`` of
:data:`CLASS_NAMES`, and ``counts`` (paths per class, same order). The combined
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

from hrdanger.models import GMM, GMR, StochasticModel, combine_gmms, combine_gmrs

__all__ = [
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
) -> list[Path]:
    """Write ``models.npz`` and ``summary.json`` into ``out_dir`` (created if needed).

    The ``.npz`` is written with a fixed timestamp so that an unchanged fit gives identical
    bytes (and no spurious diff in git).

    Returns:
      The two paths written.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {**_sm_arrays("sm_paper", sm_paper), **_sm_arrays("sm_calibrated", sm_calibrated)}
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


def _models_dir(path: str | os.PathLike | None) -> Path:
    p = package_models_dir() if path is None else Path(path)
    if not (p / "models.npz").is_file():
        raise FileNotFoundError(
            f"no fitted models in {str(p)!r} (models.npz missing); run `hrnav fit`"
        )
    return p


def load_models(path: str | os.PathLike | None = None) -> dict:
    """The fitted models as engine objects.

    Args:
      path: a folder written by :func:`save_models`; ``None``: the package's committed copy.

    Returns:
      ``{"sm_paper", "sm_calibrated"}``: ``StochasticModel``; ``"gmm_S"``, ``"gmm_R"``,
      ``"gmm_L"``: class ``GMM``; ``"gmr_S"``, ...: their ``GMR``; ``"gmm"``: the combined GMM
      (``combine_gmms`` with the class path counts); ``"gmr"``: the class-weighted
      ``MixtureGMR`` (``combine_gmrs``).
    """
    with np.load(_models_dir(path) / "models.npz", allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}

    def sm(prefix: str) -> StochasticModel:
        return StochasticModel(**{f: float(arrays[f"{prefix}.{f}"]) for f in _SM_FIELDS})

    models: dict = {"sm_paper": sm("sm_paper"), "sm_calibrated": sm("sm_calibrated")}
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


def load_summary(path: str | os.PathLike | None = None) -> dict:
    """The fit's JSON summary (BIC curves, class counts, calibration figures)."""
    return json.loads((_models_dir(path) / "summary.json").read_text())
