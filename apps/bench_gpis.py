"""Benchmark: GPIS with normals, vhdrake against gpytorch's exact GP with derivatives.

For N observations with normals (squared-exponential kernel, same hyper-parameters, float64,
gpytorch forced to exact Cholesky solves) and M = 32³ queries: times of fit, posterior mean +
gradient and variance; the agreement of the posterior means; the ratio of vhdrake's query time
to a bare ``numpy.exp`` over the same M×N pairs (the irreducible cost of an SE query); and the
time of an incremental ``add`` of one contact against a full refit.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

from vhdrake.core import cli
from vhdrake.surface import Gpis
from vhdrake.surface.posterior import chunk_rows

LENGTH_SCALE = 0.05  # m
NOISE_VALUE = 1e-3  # std of value observations
NOISE_NORMAL = 0.05  # std of gradient components


def surface_data(n: int, rng: np.random.Generator):
    """N points with outward normals on an ellipsoid with radii 6 × 4 × 3 cm."""
    radii = np.array([0.06, 0.04, 0.03])
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    p = u * radii
    normals = p / radii**2
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return p, normals


def best_of(fn, repeat: int) -> tuple[float, object]:
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def bare_exp_time(m: int, n: int, repeat: int) -> float:
    """``numpy.exp`` over m×n float64 values in the chunks vhdrake's queries use."""
    rows = chunk_rows(n)
    buf = -np.random.default_rng(0).uniform(0.0, 20.0, (rows, n))
    out = np.empty_like(buf)

    def run():
        for start in range(0, m, rows):
            k = min(rows, m - start)
            np.exp(buf[:k], out=out[:k])

    return best_of(run, repeat)[0]


def vhdrake_times(p, nrm, q, repeat: int) -> dict:
    def make():
        return Gpis(
            kernel="squared_exponential",
            length_scale=LENGTH_SCALE,
            noise_value=NOISE_VALUE,
            noise_normal=NOISE_NORMAL,
        ).fit(p, nrm)

    t_fit, model = best_of(make, repeat)
    t_mg, (f, g) = best_of(lambda: model.mean_and_gradient(q), repeat)
    t_var, var = best_of(lambda: model.variance(q), 1)
    return dict(fit_s=t_fit, mean_grad_s=t_mg, variance_s=t_var, model=model, f=f, g=g, var=var)


def add_times(n: int, rng: np.random.Generator, n_adds: int = 10) -> dict:
    """Median time of appending one contact to an n-contact model vs refitting n + 1."""
    p, nrm = surface_data(n + n_adds, rng)
    kw = dict(length_scale=LENGTH_SCALE, noise_value=NOISE_VALUE, noise_normal=NOISE_NORMAL)
    out = {}
    for kernel in ("squared_exponential", "thin_plate"):
        model = Gpis(kernel=kernel, **kw).fit(p[:n], nrm[:n])
        adds = []
        for i in range(n, n + n_adds):
            t = time.perf_counter()
            model.add(p[i : i + 1], nrm[i : i + 1])
            adds.append(time.perf_counter() - t)
        refits = []
        for i in range(n, n + 3):
            t = time.perf_counter()
            Gpis(kernel=kernel, **kw).fit(p[: i + 1], nrm[: i + 1])
            refits.append(time.perf_counter() - t)
        out[kernel] = dict(
            add_median_s=float(np.median(adds)),
            refit_median_s=float(np.median(refits)),
            speedup=float(np.median(refits) / np.median(adds)),
        )
    return out


def gpytorch_times(p, nrm, q, chunk: int) -> dict:
    """Exact GP with RBFKernelGrad: fit (training caches), mean + gradient, variance."""
    import gpytorch
    import torch

    torch.set_default_dtype(torch.float64)
    X = torch.from_numpy(p)
    Y = torch.from_numpy(np.column_stack([np.zeros(len(p)), -nrm]))  # [f, ∇f] targets

    class GradGP(gpytorch.models.ExactGP):
        def __init__(self, likelihood):
            super().__init__(X, Y, likelihood)
            self.mean_module = gpytorch.means.ConstantMeanGrad()
            self.covar_module = gpytorch.kernels.RBFKernelGrad()

        def forward(self, x):
            return gpytorch.distributions.MultitaskMultivariateNormal(
                self.mean_module(x), self.covar_module(x)
            )

    likelihood = gpytorch.likelihoods.MultitaskGaussianLikelihood(
        num_tasks=4,
        has_global_noise=False,
        has_task_noise=True,
        noise_constraint=gpytorch.constraints.GreaterThan(1e-12),
    )
    likelihood.task_noises = torch.tensor([NOISE_VALUE**2] + [NOISE_NORMAL**2] * 3)
    model = GradGP(likelihood)
    model.covar_module.lengthscale = LENGTH_SCALE
    model.mean_module.constant.data.fill_(0.0)
    model.eval()
    likelihood.eval()
    settings = (
        gpytorch.settings.fast_computations(
            covar_root_decomposition=False, log_prob=False, solves=False
        ),
        gpytorch.settings.max_cholesky_size(10**9),
        gpytorch.settings.fast_pred_var(False),
        gpytorch.settings.cholesky_jitter(float_value=1e-6, double_value=1e-12),
    )
    Q = torch.from_numpy(q)
    with torch.no_grad():
        for s in settings:
            s.__enter__()
        try:
            t = time.perf_counter()
            _ = model(Q[:1]).mean  # builds and caches the training solve
            t_fit = time.perf_counter() - t
            t = time.perf_counter()
            means = [model(Q[i : i + chunk]).mean for i in range(0, len(Q), chunk)]
            t_mg = time.perf_counter() - t
            t = time.perf_counter()
            var = [model(Q[i : i + chunk]).variance[:, 0] for i in range(0, len(Q), chunk)]
            t_var = time.perf_counter() - t
        finally:
            for s in reversed(settings):
                s.__exit__(None, None, None)
    mean = torch.cat(means).numpy()
    return dict(
        fit_s=t_fit,
        mean_grad_s=t_mg,
        variance_s=t_var,
        f=mean[:, 0],
        g=mean[:, 1:],
        var=torch.cat(var).numpy(),
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument(
        "--json",
        type=cli.output_file(make_parents=True),
        required=True,
        help="where to write results",
    )
    parser.add_argument("--quick", action="store_true", help="N ∈ {100, 250}, M = 16³")
    parser.add_argument("--no_gpytorch", action="store_true", help="skip the peer")
    parser.add_argument("--seed", type=cli.nonnegative_int, default=0)
    cli.add_standard_arguments(parser)
    args = parser.parse_args(argv)

    sizes = [100, 250] if args.quick else [100, 250, 500, 1000]
    side = 16 if args.quick else 32
    rng = np.random.default_rng(args.seed)
    axis = np.linspace(-0.08, 0.08, side)
    q = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), -1).reshape(-1, 3)
    rows = []
    for n in sizes:
        p, nrm = surface_data(n, rng)
        ours = vhdrake_times(p, nrm, q, repeat=3)
        t_exp = bare_exp_time(len(q), len(ours["model"].observation_points), repeat=5)
        row = dict(
            N=n,
            M=len(q),
            vhdrake=dict(
                fit_s=ours["fit_s"],
                mean_grad_s=ours["mean_grad_s"],
                variance_s=ours["variance_s"],
                total_s=ours["fit_s"] + ours["mean_grad_s"] + ours["variance_s"],
            ),
            bare_exp_s=t_exp,
            mean_grad_over_exp=ours["mean_grad_s"] / t_exp,
            variance_over_exp=ours["variance_s"] / t_exp,
        )
        if not args.no_gpytorch:
            peer = gpytorch_times(p, nrm, q, chunk=512)
            scale = np.abs(peer["f"]).max()
            row["gpytorch"] = dict(
                fit_s=peer["fit_s"],
                mean_grad_s=peer["mean_grad_s"],
                variance_s=peer["variance_s"],
                total_s=peer["fit_s"] + peer["mean_grad_s"] + peer["variance_s"],
            )
            row["speedup"] = row["gpytorch"]["total_s"] / row["vhdrake"]["total_s"]
            row["max_rel_diff_mean"] = float(np.abs(ours["f"] - peer["f"]).max() / scale)
            row["max_rel_diff_gradient"] = float(
                np.abs(ours["g"] - peer["g"]).max() / np.abs(peer["g"]).max()
            )
            row["max_abs_diff_variance"] = float(np.abs(ours["var"] - peer["var"]).max())
        print(json.dumps(row), flush=True)
        rows.append(row)
    adds = {str(n): add_times(n, rng) for n in (100, 500)}
    print(json.dumps(dict(incremental_add=adds)), flush=True)
    result = dict(
        benchmark="bench_gpis",
        quick=args.quick,
        machine=dict(platform=platform.platform(), cpus=os.cpu_count()),
        hyper_parameters=dict(
            kernel="squared_exponential",
            length_scale=LENGTH_SCALE,
            noise_value=NOISE_VALUE,
            noise_normal=NOISE_NORMAL,
        ),
        rows=rows,
        incremental_add=adds,
    )
    args.json.parent.mkdir(parents=True, exist_ok=True)
    cli.write_text_atomic(args.json, json.dumps(result, indent=2))
    print(f"wrote {args.json}")


if __name__ == "__main__":
    sys.exit(cli.run_app(main))
