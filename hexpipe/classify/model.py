"""The terrain classifier network (torch) and its ONNX export (opset 13, static (1, W, F)).

A small 1-D CNN over the window's time axis: per-feature standardisation (the training set's
mean and std live inside the graph, so the runtime feeds raw feature rows), three strided
convolutions (W -> W/2 -> W/4 -> W/8 time steps; `stem_stride` 4: W -> W/4 -> W/8 -> W/16, half
the multiply-adds: the first convolution over all 53 features is two thirds of the cost),
optionally after removing each window's own mean (`demean`: per-episode offsets such as the
heading, the gyro bias or joint zeros then cannot be memorised), flatten (keeps *where* in the
window a pattern sits: the newest rows decide a terrain change), one linear layer, softmax.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from hexpipe import __version__, jsonio
from hexpipe.errors import HexpipeError
from hexpipe.runtime.terrain import INPUT_NAME, METADATA_KEY, OUTPUT_NAME

OPSET = 13


def build_net(n_features: int, window: int, n_labels: int, mean: np.ndarray, std: np.ndarray,
              width: int = 32, demean: bool = False, dropout: float = 0.0,
              stem_stride: int = 2):
    import torch
    from torch import nn

    class TerrainCNN(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.register_buffer("mean", torch.as_tensor(mean, dtype=torch.float32))
            self.register_buffer("inv_std", torch.as_tensor(1.0 / std, dtype=torch.float32))
            self.convs = nn.Sequential(
                nn.Conv1d(n_features, width, 5, stride=stem_stride, padding=2), nn.ReLU(),
                nn.Conv1d(width, width, 5, stride=2, padding=2), nn.ReLU(),
                nn.Conv1d(width, width, 3, stride=2, padding=1), nn.ReLU())
            with torch.no_grad():
                steps = self.convs(torch.zeros(1, n_features, window)).shape[-1]
            self.drop = nn.Dropout(dropout)
            self.head = nn.Linear(width * steps, n_labels)

        def logits(self, x):  # x: (B, W, F) raw feature rows
            z = (x - self.mean) * self.inv_std
            if demean:  # per-window offsets (heading, gyro bias, joint zeros) carry no terrain
                z = z - z.mean(dim=1, keepdim=True)
            return self.head(self.drop(self.convs(z.transpose(1, 2)).flatten(1)))

        def forward(self, x):
            return torch.softmax(self.logits(x), dim=-1)

    return TerrainCNN()


def export_onnx(net, path: Path, window: int, n_features: int, metadata: dict) -> dict:
    """Export `net` (softmax output) to `path` with `metadata` under hexpipe.classifier."""
    import onnx
    import torch

    net.eval()
    dummy = torch.zeros((1, window, n_features), dtype=torch.float32)
    tmp = path.with_name(path.name + ".tmp")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(net, (dummy,), str(tmp), input_names=[INPUT_NAME],
                          output_names=[OUTPUT_NAME], opset_version=OPSET, dynamo=False,
                          do_constant_folding=True, dynamic_axes=None)
    model = onnx.load(str(tmp))
    del model.metadata_props[:]
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, jsonio.dumps(metadata, sort_keys=True)
    model.producer_name, model.producer_version = "hexpipe", __version__
    model.doc_string = (f"hexpipe terrain classifier: window [1, {window}, {n_features}] float32 "
                        f"-> probs [1, {len(metadata['labels'])}]; metadata {METADATA_KEY}")
    onnx.checker.check_model(model)
    opsets = {o.domain or "ai.onnx": o.version for o in model.opset_import}
    if opsets.get("ai.onnx") != OPSET:  # pragma: no cover
        raise HexpipeError(f"exported opset {opsets} is not {OPSET}")
    onnx.save(model, str(path))
    tmp.unlink()
    return {"opset": OPSET, "ops": sorted({n.op_type for n in model.graph.node}),
            "bytes": path.stat().st_size,
            "parameters": int(sum(p.numel() for p in net.parameters()))}


def set_metadata(path: Path, metadata: dict) -> None:
    """Replace the `hexpipe.classifier` metadata of an exported classifier (the graph as is)."""
    import onnx

    model = onnx.load(str(path))
    del model.metadata_props[:]
    entry = model.metadata_props.add()
    entry.key, entry.value = METADATA_KEY, jsonio.dumps(metadata, sort_keys=True)
    tmp = path.with_name(path.name + ".tmp")
    onnx.save(model, str(tmp))
    tmp.replace(path)
