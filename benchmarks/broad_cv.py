"""Cross-validation of the default filter's choices on BROAD: how it does on trials it was not tuned on.

    python benchmarks/broad_cv.py [FOLDER]

Only 8 trials are at hand, so the choices the default filter makes from data (learning the first
field reference at rest, the soft rejection, the heading gate, the bias forgetting time, the dip
threshold) are checked by cross-validation over a small grid of them:

- 4/4 folds: for each way of splitting the trials into two halves (35), tune on one half (the grid
  point with the lowest mean total RMSE there) and score on the other, and the reverse (70 folds);
- leave-one-out: tune on 7, score on the 8th, for each trial.

Held-out figures are compared with VQF (default parameters) on the same held-out trials, run here;
the leave-one-out also gives the default filter's ``--offline`` estimate at the point chosen for
each held-out trial, beside VQF's offline mode.
Everything else stays at the defaults. Prints the machine like benchmarks/broad.py.
"""

from __future__ import annotations

import argparse
import itertools
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

import broad  # noqa: E402  (the benchmark next to this file: machine(), the VQF runner)

from ahrs_viz import fusion, metrics  # noqa: E402
from ahrs_viz.formats import load  # noqa: E402
from ahrs_viz.formats.broad import BROAD_TO_FRD  # noqa: E402

GRID = {
    "mag_first_at_rest": (False, True),
    "mag_soft": (False, True),
    "mag_gate": (0.0, 10.0),
    "bias_forgetting_time": (10.0, 30.0, 100.0),
    "mag_dip_th": (7.0, 10.0),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", nargs="?", default=str(ROOT.parent / "shared" / "data" / "broad"))
    args = ap.parse_args(argv)
    files = sorted(Path(args.folder).glob("*.hdf5"))
    if not files:
        print(f"no BROAD trials (*.hdf5) in {args.folder}", file=sys.stderr)
        return 2
    print("machine:", broad.machine())
    trials = [load(p) for p in files]
    ids = [p.name[:2] for p in files]
    n = len(trials)

    vqf = vqf_off = None
    if broad.version("vqf"):

        def peer(run):
            return np.array(
                [
                    metrics.rmse_deg(
                        run(d, tuple(a @ BROAD_TO_FRD for a in (d.gyr, d.acc, d.mag)))[0], d.ref_q, d.movement
                    )["total_rmse_deg"]
                    for d in trials
                ]
            )

        vqf = peer(broad.run_vqf)
        vqf_off = peer(broad.run_vqf_offline)
    points = [dict(zip(GRID, values, strict=True)) for values in itertools.product(*GRID.values())]
    scores = np.empty((len(points), n))
    for i, kw in enumerate(points):
        for j, d in enumerate(trials):
            q = fusion.create("default", **kw).run(d.t, d.gyr, d.acc, d.mag)
            scores[i, j] = metrics.rmse_deg(q, d.ref_q, d.movement)["total_rmse_deg"]
    defaults = {k: getattr(fusion.filter_class("default").Params(), k) for k in GRID}
    d_index = points.index(defaults) if defaults in points else None

    def short(kw):
        return ", ".join(f"{k}={v:g}" if not isinstance(v, bool) else f"{k}={v}" for k, v in kw.items())

    print(f"\ngrid of {len(points)} points over {', '.join(GRID)}; total RMSE (°) per trial:")
    print(f"{'':<4}" + "".join(f"{t:>7}" for t in ids) + f"{'mean':>8}  point")
    for i in np.argsort(scores.mean(1)):
        mark = " <- defaults" if i == d_index else ""
        print(
            f"{'':<4}" + "".join(f"{x:7.2f}" for x in scores[i]) + f"{scores[i].mean():8.3f}  {short(points[i])}{mark}"
        )
    if vqf is not None:
        print("VQF " + "".join(f"{x:7.2f}" for x in vqf) + f"{vqf.mean():8.3f}")

    half = n // 2
    folds = []
    for a in itertools.combinations(range(n), half):
        if 0 not in a:
            continue
        b = tuple(i for i in range(n) if i not in a)
        folds += [(a, b), (b, a)]
    held, wins, margins = [], 0, []
    for tune, test in folds:
        best = int(np.argmin(scores[:, list(tune)].mean(1)))
        h = scores[best, list(test)].mean()
        held.append(h)
        if vqf is not None:
            v = vqf[list(test)].mean()
            wins += h < v
            margins.append(h - v)
    print(
        f"\n{len(folds)} folds, tuned on {half} trials and scored on the other {n - half}: held-out mean total RMSE "
        f"{np.mean(held):.3f}° (range {np.min(held):.2f}-{np.max(held):.2f})"
    )
    if vqf is not None:
        print(
            f"  VQF on the same held-out trials: {np.mean(vqf):.3f}° on average; ours lower in {wins}/{len(folds)} "
            f"folds; largest excess over VQF {max(margins):+.3f}°"
        )
    print("\nleave-one-out (tuned on the other trials); --offline: the offline estimate at the same point:")
    loo, loo_off = [], []
    for j in range(n):
        tune = [i for i in range(n) if i != j]
        best = int(np.argmin(scores[:, tune].mean(1)))
        loo.append(scores[best, j])
        d = trials[j]
        q = broad.run_offline("default", d, None, **points[best])[0]
        loo_off.append(metrics.rmse_deg(q, d.ref_q, d.movement)["total_rmse_deg"])
        v = f", VQF {vqf[j]:.2f}, VQF offline {vqf_off[j]:.2f}" if vqf is not None else ""
        print(f"  {ids[j]}: {scores[best, j]:.2f}°, --offline {loo_off[j]:.2f}°{v} with {short(points[best])}")
    v = f", VQF {vqf.mean():.3f}°, VQF offline {vqf_off.mean():.3f}°" if vqf is not None else ""
    print(f"  mean {np.mean(loo):.3f}°, --offline {np.mean(loo_off):.3f}°{v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
