"""Training of the grasp metric: BCE on the soft labels (P(FC), and P(FC_env) where the network
has that head: the mean of their BCEs), Adam, checkpoints, exact resume.

:func:`train` runs epochs over the training rows of a :class:`~vhdrake.learning.dataset.Split`
in a seeded order (epoch ``e`` visits ``default_rng([seed, e]).permutation(train)`` in batches
of ``batch_size``), computing the features of every batch on the fly — with ``prefetch``
(default) the next batch's in a background thread while the network trains on this one, so the
summary's ``feature_s_per_sample`` is then the time spent *waiting* for features. Every
``checkpoint_every`` steps, at the end of every epoch and when it stops early (``max_steps``,
``max_minutes``) it writes ``checkpoint.pt`` atomically (temporary file + ``os.replace``):
the model, the optimizer, torch's RNG state (dropout), the sampler position (epoch, batch) and
the history. ``resume=True`` restores all of it, so N steps straight and N/2 + resume + N/2
give identical weights (same thread count and precision). The network and its grids are in
``channels_last_3d`` memory order (oneDNN's fast layout for conv3d, also in float32). With
``bf16`` the forward pass runs under CPU bf16 autocast (faster on CPUs with AMX/AVX-512 bf16,
much slower where bf16 is emulated; the default uses it where it is native,
:func:`native_bf16`); weights and the optimizer stay float32.

Validation (model in eval mode, no dropout) on a fixed subset of the validation rows every
``val_every`` steps and on all of them after every epoch (``epoch_val``) and at the end (an
early stop with ``stop_val="subset"`` validates the subset only): :mod:`~vhdrake.learning.metrics`
of the P(FC) head, and of the P(FC_env) head (if any) with keys prefixed ``pfc_env_``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from vhdrake.core.files import write_atomic
from vhdrake.learning.dataset import Batch, GraspDataset, Split
from vhdrake.learning.features import FeatureParams
from vhdrake.learning.metrics import SUCCESS_PFC, per_scene_top1, roc_auc, validation_metrics
from vhdrake.learning.network import GraspMetricNet, NetworkConfig, build_network

CHECKPOINT = "checkpoint.pt"
WEIGHTS = "grasp_metric.pt"
WEIGHTS_FORMAT = "vhdrake grasp metric v1"
STOP_VALIDATIONS = ("full", "subset")  # TrainConfig.stop_val


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """How to train (units in comments)."""

    epochs: int = 4  # passes over the training rows (count)
    batch_size: int = 64  # samples per step (count)
    lr: float = 1e-4  # Adam learning rate
    seed: int = 0  # initial weights, dropout and sample order
    bf16: bool | None = None  # CPU bf16 autocast; None: native_bf16()
    threads: int = 1  # torch intra-op threads
    checkpoint_every: int = 2000  # steps between checkpoints
    val_every: int = 500  # steps between subset validations (0: epoch ends only)
    val_subset: int = 2048  # validation rows of the subset validation (count)
    epoch_val: bool = True  # validate on all validation rows after every epoch (else: at the end)
    log_every: int = 50  # steps per training-loss point of the history
    max_steps: int | None = None  # stop after this many steps in all (then checkpoint)
    max_minutes: float | None = None  # stop after this wall time of this call, min
    prefetch: bool = True  # the next batch's features in a background thread (a second core)
    # validation when a call stops early (max_steps, max_minutes): "full" (all validation
    # rows) or "subset" (val_subset rows; a training spread over many calls then validates
    # fully once, when it ends)
    stop_val: str = "full"

    def __post_init__(self):
        if self.bf16 is None:
            object.__setattr__(self, "bf16", native_bf16())
        for name in ("epochs", "batch_size", "threads", "checkpoint_every", "log_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"{name}: expected a positive integer, got {v!r}")
        if not (isinstance(self.val_every, int) and self.val_every >= 0):
            raise ValueError(f"val_every: expected an integer ≥ 0, got {self.val_every!r}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr: expected a positive learning rate, got {self.lr}")
        if self.max_steps is not None and self.max_steps < 1:
            raise ValueError(f"max_steps: expected ≥ 1 or None, got {self.max_steps}")
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes: expected > 0 or None, got {self.max_minutes}")
        if self.stop_val not in STOP_VALIDATIONS:
            raise ValueError(f"stop_val: expected one of {STOP_VALIDATIONS}, got {self.stop_val!r}")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


def native_bf16() -> bool:
    """Whether this CPU does bf16 matrix maths natively (AVX-512 BF16 or AMX, through oneDNN).
    Elsewhere bf16 autocast is emulated: the network's training step took 6.0 s against 0.65 s in
    float32 on an AVX2-only CPU (batch 64, one thread)."""
    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def autocast(bf16: bool):
    return torch.autocast("cpu", dtype=torch.bfloat16) if bf16 else contextlib.nullcontext()


def as_input(grid: torch.Tensor) -> torch.Tensor:
    """A grid batch (B, 2, s, s, s) in the network's memory order, ``channels_last_3d``."""
    return grid.contiguous(memory_format=torch.channels_last_3d)


def in_memory_order(model: GraspMetricNet) -> GraspMetricNet:
    """The model with its weights in ``channels_last_3d`` order (in place), as it runs."""
    return model.to(memory_format=torch.channels_last_3d)


def predict(model: GraspMetricNet, grid, pose, preshape, bf16: bool) -> torch.Tensor:
    """Probabilities (B, len(model.config.outputs)) float32, without gradients (the caller sets
    the mode)."""
    with torch.inference_mode(), autocast(bf16):
        logits = model(as_input(grid), pose, preshape)
    return torch.sigmoid(logits.float())


def evaluate(model, dataset: GraspDataset, rows, bf16: bool, batch: int = 256) -> np.ndarray:
    """Predicted probabilities (N, len(outputs)) of dataset ``rows`` (model switched to eval
    and back)."""
    was_training = model.training
    model.eval()
    out = []
    try:
        for i in range(0, len(rows), batch):
            b = dataset.batch(rows[i : i + batch], model.config.outputs)
            out.append(predict(model, b.grid, b.pose, b.preshape, bf16).numpy())
    finally:
        model.train(was_training)
    k = len(model.config.outputs)
    return np.concatenate(out) if out else np.zeros((0, k), np.float32)


def save_atomic(obj, path) -> Path:
    """``torch.save(obj)`` to ``path`` atomically and synced to disk."""
    buffer = io.BytesIO()
    torch.save(obj, buffer)
    return write_atomic(path, buffer.getvalue(), fsync=True)


def weights_dict(model: GraspMetricNet, features: FeatureParams, info: dict) -> dict:
    """What ships: the architecture, the feature encoding, float32 weights and metadata."""
    return dict(
        format=WEIGHTS_FORMAT,
        network=model.config.to_dict(),
        features=dataclasses.asdict(features),
        state_dict={k: v.detach().float().contiguous() for k, v in model.state_dict().items()},
        info=info,
    )


def load_weights(path) -> tuple[GraspMetricNet, FeatureParams, dict]:
    """(model in eval mode, feature parameters, info) from a weights file; raises ValueError
    naming ``path`` when it is missing, unreadable or not grasp-metric weights."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grasp metric weights: no file {str(path)!r}")
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
        if not isinstance(d, dict) or d.get("format") != WEIGHTS_FORMAT:
            raise ValueError(f"not a {WEIGHTS_FORMAT!r} file")
        model = in_memory_order(build_network(NetworkConfig.from_dict(d["network"])))
        model.load_state_dict(d["state_dict"])
        features = FeatureParams(**d["features"])
    except Exception as err:  # torch raises many types on a torn or foreign file
        raise ValueError(
            f"grasp metric weights: {str(path)!r} is corrupt or of another format "
            f"({type(err).__name__}: {err})"
        ) from err
    model.eval()
    return model, features, dict(d.get("info", {}))


class _Batches:
    """Training batches: ``get(rows, ahead)`` returns the batch of ``rows`` and, with
    ``prefetch``, starts computing the batch of ``ahead`` (the next rows) in a background thread
    (the features' compiled kernel releases the GIL), so the next batch's features
    overlap this step's network. Batches are pure functions of their rows: the weights do not
    depend on it."""

    def __init__(self, dataset: GraspDataset, outputs, prefetch: bool):
        self._dataset, self._outputs = dataset, tuple(outputs)
        self._pool = ThreadPoolExecutor(1, thread_name_prefix="features") if prefetch else None
        self._ahead: tuple[np.ndarray, Future] | None = None

    def get(self, rows: np.ndarray, ahead: np.ndarray) -> Batch:
        if self._ahead is not None and np.array_equal(self._ahead[0], rows):
            batch = self._ahead[1].result()
        else:
            batch = self._dataset.batch(rows, self._outputs)
        self._ahead = None
        if self._pool is not None and len(ahead):
            job = self._pool.submit(self._dataset.batch, ahead, self._outputs)
            self._ahead = (ahead, job)
        return batch

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


@dataclass
class TrainState:
    """Where training stands: the sampler position and the history."""

    step: int = 0  # optimizer steps done in all
    epoch: int = 0  # current epoch (0-based)
    batch: int = 0  # batches of the current epoch done
    history: dict = dataclasses.field(default_factory=lambda: dict(train=[], val=[]))


def _order(split: Split, seed: int, epoch: int) -> np.ndarray:
    return split.train[np.random.default_rng([int(seed), int(epoch)]).permutation(len(split.train))]


def _val_subset(split: Split, seed: int, n: int) -> np.ndarray:
    if len(split.val) <= n:
        return split.val
    rng = np.random.default_rng([int(seed), 99])
    return np.sort(rng.choice(split.val, size=n, replace=False))


def _checkpoint(path, model, opt, state: TrainState, meta: dict) -> None:
    save_atomic(
        dict(
            model=model.state_dict(),
            optimizer=opt.state_dict(),
            torch_rng=torch.get_rng_state(),
            step=state.step,
            epoch=state.epoch,
            batch=state.batch,
            history=state.history,
            meta=meta,
        ),
        path,
    )


def _compatible(saved: dict, meta: dict, path) -> None:
    saved = dict(saved)  # a network config from before a field existed has its default
    saved["network"] = NetworkConfig.from_dict(saved["network"]).to_dict()
    for key in ("network", "features", "split_val_objects", "batch_size", "seed", "train_rows"):
        if saved.get(key) != meta.get(key):
            raise ValueError(
                f"--resume: {str(path)!r} was trained with another {key} "
                f"({saved.get(key)!r} vs {meta.get(key)!r})"
            )


def train(
    dataset: GraspDataset,
    split: Split,
    out,
    config: TrainConfig,
    network: NetworkConfig | None = None,
    resume: bool = False,
    progress: bool = True,
) -> tuple[GraspMetricNet, dict]:
    """Train into ``out`` (``checkpoint.pt``, ``grasp_metric.pt`` = final weights); returns
    the model and a summary (timings, samples/s, last validation metrics, history)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(config.threads)
    network = network or NetworkConfig(grid_size=dataset.params.size)
    meta = dict(
        network=network.to_dict(),
        features=dataclasses.asdict(dataset.params),
        split_val_objects=list(split.val_objects),
        batch_size=config.batch_size,
        seed=config.seed,
        train_rows=int(len(split.train)),
    )
    dataset.labels(np.arange(len(dataset)), network.outputs)  # every head's label is there
    torch.manual_seed(config.seed)
    model = in_memory_order(build_network(network))
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    state = TrainState()
    ckpt = out / CHECKPOINT
    if resume:
        if not ckpt.is_file():
            raise ValueError(f"--resume: no checkpoint {str(ckpt)!r}")
        saved = torch.load(ckpt, map_location="cpu", weights_only=True)
        _compatible(saved["meta"], meta, ckpt)
        model.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        torch.set_rng_state(saved["torch_rng"])
        state = TrainState(saved["step"], saved["epoch"], saved["batch"], saved["history"])
    val_rows = _val_subset(split, config.seed, config.val_subset)
    steps_per_epoch = math.ceil(len(split.train) / config.batch_size)
    total = steps_per_epoch * config.epochs
    if config.max_steps is not None:
        total = min(total, config.max_steps)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total, initial=min(state.step, total), unit="step", dynamic_ncols=True)
    t_start = time.perf_counter()
    t_feat = t_net = 0.0
    samples = 0
    losses: list[float] = []
    stopped = "done"
    model.train()

    last_prob: dict = {}

    def validate(rows, full: bool) -> dict:
        prob = evaluate(model, dataset, rows, config.bf16)
        if full:
            last_prob.update(step=state.step, prob=prob)
        m = validation_metrics(prob[:, 0], dataset.pfc[rows])
        for i, name in enumerate(network.outputs[1:], start=1):
            labels = dataset.labels(rows, (name,))[:, 0]
            m.update({f"{name}_{k}": v for k, v in validation_metrics(prob[:, i], labels).items()})
        state.history["val"].append(dict(step=state.step, epoch=state.epoch, full=full, **m))
        return m

    batches = _Batches(dataset, network.outputs, config.prefetch)
    while state.epoch < config.epochs and stopped == "done":
        order = _order(split, config.seed, state.epoch)
        while state.batch < steps_per_epoch:
            if config.max_steps is not None and state.step >= config.max_steps:
                stopped = "max_steps"
                break
            if config.max_minutes and time.perf_counter() - t_start > 60 * config.max_minutes:
                stopped = "max_minutes"
                break
            rows = order[state.batch * config.batch_size : (state.batch + 1) * config.batch_size]
            ahead = order[
                (state.batch + 1) * config.batch_size : (state.batch + 2) * config.batch_size
            ]
            t0 = time.perf_counter()
            b = batches.get(rows, ahead)
            t1 = time.perf_counter()
            with autocast(config.bf16):
                logits = model(as_input(b.grid), b.pose, b.preshape)
            loss = F.binary_cross_entropy_with_logits(logits.float(), b.label)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            t_net += time.perf_counter() - t1
            t_feat += t1 - t0
            samples += len(rows)
            losses.append(float(loss.detach()))
            state.step += 1
            state.batch += 1
            if state.step % config.log_every == 0:
                state.history["train"].append(
                    dict(step=state.step, epoch=state.epoch, loss=float(np.mean(losses)))
                )
                losses = []
            if config.val_every and state.step % config.val_every == 0 and len(val_rows):
                m = validate(val_rows, False)
                if bar is not None:
                    bar.set_postfix(val_bce=f"{m['bce']:.4f}", auc=f"{m['auc']:.3f}")
            if state.step % config.checkpoint_every == 0:
                _checkpoint(ckpt, model, opt, state, meta)
            if bar is not None:
                bar.update(1)
        if stopped == "done":
            state.epoch += 1
            state.batch = 0
            if len(split.val) and config.epoch_val:
                validate(split.val, True)
            _checkpoint(ckpt, model, opt, state, meta)
    batches.close()
    if bar is not None:
        bar.close()
    _checkpoint(ckpt, model, opt, state, meta)
    wall = time.perf_counter() - t_start
    final = None
    if len(split.val):
        last = state.history["val"][-1] if state.history["val"] else None
        full = stopped == "done" or config.stop_val == "full" or not len(val_rows)
        if last is None or last["full"] < full or last["step"] != state.step:
            final = validate(split.val if full else val_rows, full)
        else:
            final = {k: v for k, v in last.items() if k not in ("step", "epoch", "full")}
        _checkpoint(ckpt, model, opt, state, meta)
    if final is not None and last_prob.get("step") == state.step:
        final = dict(final)
        final["top1"] = per_scene_top1(
            dict(learned=last_prob["prob"][:, 0], epsilon=dataset.epsilon[split.val]),
            dataset.pfc[split.val],
            dataset.scene[split.val],
        )
        final["epsilon_auc"] = roc_auc(
            dataset.epsilon[split.val], dataset.pfc[split.val] > SUCCESS_PFC
        )
    info = dict(step=state.step, epoch=state.epoch, batch=state.batch, val=final)
    save_atomic(weights_dict(model, dataset.params, info), out / WEIGHTS)
    summary = dict(
        stopped=stopped,
        steps=state.step,
        epochs_completed=state.epoch,
        batch_in_epoch=state.batch,
        steps_per_epoch=steps_per_epoch,
        samples_this_call=samples,
        wall_s=wall,
        samples_per_s=samples / max(t_feat + t_net, 1e-9),
        feature_s_per_sample=t_feat / max(samples, 1),
        net_s_per_sample=t_net / max(samples, 1),
        val=final,
        config=config.to_dict(),
        network=network.to_dict(),
        features=dataclasses.asdict(dataset.params),
        history=state.history,
    )
    return model, summary
