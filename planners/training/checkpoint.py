"""A training run's checkpoint: the model (safe model-file format) and its reward statistics.

``OUT/checkpoint/model.zip`` is written by :func:`planners.rl.model_file.save_policy` (SB3's
zip plus our metadata, so it is also a loadable policy); ``vecnormalize.json`` holds the
running return statistics of the reward normalisation as plain JSON. Restoring reads only
the zip's tensor entries (the policy and its optimizer, ``torch.load(weights_only=True)``)
into a model built afresh from the run's config: like loading a policy, nothing is unpickled.
Both files are replaced atomically, so a Ctrl-C or a crash while writing leaves the previous
checkpoint whole.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
from pathlib import Path

import numpy as np

from ga_drive_env.config import EnvConfig
from planners.rl.model_file import MAX_FILE_BYTES, read_metadata, save_policy

RECORD = "training.json"
"""A run's record: status, steps, timing, config (rewritten with every checkpoint)."""
FOLDER = "checkpoint"
"""The checkpoint's folder inside a run's folder."""
MODEL = "model.zip"
"""The checkpoint's model file."""
NORMALIZATION = "vecnormalize.json"
"""The reward normalisation's running statistics (a run with ``normalize_reward``)."""


def replace_atomically(path: Path, write) -> Path:
    """Call ``write(temporary path)``, then move that file onto ``path`` in one step."""
    partial = path.with_name(f"{path.stem}.partial{path.suffix}")
    write(partial)
    os.replace(partial, path)
    return path


def save_checkpoint(model, run: Path, config: EnvConfig, training: dict,
                    normalization=None) -> Path:
    """Write ``run/checkpoint/``: ``model`` with ``training`` in its metadata, the statistics.

    ``normalization`` is the run's ``VecNormalize`` (or None without reward normalisation).
    Returns the checkpoint's model file.
    """
    folder = run / FOLDER
    folder.mkdir(parents=True, exist_ok=True)
    if normalization is not None:
        stats = normalization.ret_rms
        text = json.dumps({"ret_rms": {"mean": float(stats.mean), "var": float(stats.var),
                                       "count": float(stats.count)}})
        replace_atomically(folder / NORMALIZATION, lambda p: p.write_text(text))
    return replace_atomically(folder / MODEL,
                              lambda p: save_policy(model, p, config, training))


def load_checkpoint(model, run: Path, normalization=None) -> dict:
    """Load ``run``'s checkpoint into ``model`` (built with the run's config); its record.

    Sets the policy's and the optimizers' state and, with ``normalization``, the return
    statistics. Returns the ``training`` record of the checkpoint's metadata.

    Raises:
        ValueError: naming the file, when the checkpoint is missing, of another algorithm,
            or its tensors do not fit ``model``.
    """
    import torch

    path = run / FOLDER / MODEL
    meta = read_metadata(path)  # validates the file (and says when it is missing)
    algorithm = type(model).__name__.lower()
    if meta.algorithm != algorithm:
        raise ValueError(f"checkpoint {str(path)!r} holds a {meta.algorithm} model, "
                         f"the run is {algorithm}")
    names = model._get_torch_save_params()[0]  # "policy", "policy.optimizer", ...
    params = {}
    with zipfile.ZipFile(path) as archive:
        for name in names:
            entry = archive.getinfo(f"{name}.pth")
            if entry.file_size > MAX_FILE_BYTES:
                raise ValueError(f"checkpoint {str(path)!r}: {entry.filename} is larger "
                                 f"than {MAX_FILE_BYTES} bytes")
            params[name] = torch.load(io.BytesIO(archive.read(entry)), map_location="cpu",
                                      weights_only=True)
    try:
        model.set_parameters(params, exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError) as err:
        raise ValueError(f"checkpoint {str(path)!r} does not fit the run's model "
                         f"({str(err)[:300]})") from None
    if normalization is not None:
        stats = json.loads((run / FOLDER / NORMALIZATION).read_text())["ret_rms"]
        normalization.ret_rms.mean = np.asarray(stats["mean"], dtype=np.float64)
        normalization.ret_rms.var = np.asarray(stats["var"], dtype=np.float64)
        normalization.ret_rms.count = float(stats["count"])
    return meta.training
