"""The twin's whole add-on against the LTD run it follows, measured side by side in one run
(paper section 4: the add-on costs under 8 % of the LTD run; the target here is under 2 %).

For the paper's train (19 vehicles, the paper's layout R = 600 m, E = 0.10 m, 5 per mille up,
20 m/s) and each model folder given, the runs alternate: one LTD run (``railtwin.ltd.simulate``,
the whole Python call), then ``DigitalTwin.assess`` on it (features by the compiled kernel,
prediction with std, flags, limits, exceedance probabilities: the arrays a caller gets), then
``assess`` once more on the same run (everything it touches now in cache: the bound that no
arrangement of memory can beat), then ``Assessment.table()`` (the pandas table, built only on
request); then another LTD run and the features alone. Prints the best times and the add-on as
a share of the LTD run, with its parts.

    python benchmarks/bench_twin.py --models DIR/models/lssvm DIR/models/gp+physics
"""

from __future__ import annotations

import argparse
import time
import warnings

import railtwin
from railtwin.chain import feature_matrix
from railtwin.twin import DigitalTwin


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", required=True, help="model folders (railtwin fit)")
    ap.add_argument("--repeat", type=int, default=15, help="alternating LTD + twin runs")
    args = ap.parse_args()
    consist = railtwin.Consist.paper_default()
    track = railtwin.Track.single_curve(600.0, 0.10, 0.001, 200.0, 0.005)

    def ltd_run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return railtwin.ltd.simulate(consist, track, 20.0)

    print(
        f"{'model':>18} {'engine':>7} {'LTD ms':>8} {'assess ms':>10} {'assess/LTD':>11} "
        f"{'features':>9} {'rest':>7} {'again':>7} {'table() ms':>11} "
        f"{'in the call: feat/pred/rest ms':>31}"
        f"   (best of {args.repeat}, CPU time)"
    )
    for folder in args.models:
        twin = DigitalTwin.load(folder)
        ltd = ltd_run()
        twin.assess(ltd, track)  # one-off imports and set-up, paid once by an LTD code
        feature_matrix(ltd, track, twin.spec)
        t_ltd, t_assess, t_feat, t_table, t_parts, t_again = [], [], [], [], [], []
        for _ in range(args.repeat):
            c0 = time.process_time()
            ltd = ltd_run()
            c1 = time.process_time()
            verdict = twin.assess(ltd, track)
            c2 = time.process_time()
            parts = twin.last_timings  # wall time of the parts of that same assess
            t_parts.append((parts["features_s"], parts["predict_s"], parts["limits_s"]))
            twin.assess(ltd, track)  # again on the same run: all of it in cache
            c3 = time.process_time()
            verdict.table()
            t_table.append(time.process_time() - c3)
            t_again.append(c3 - c2)
            t_ltd.append(c1 - c0)
            t_assess.append(c2 - c1)
            # the features alone, right after another run (the same cold caches)
            ltd = ltd_run()
            c4 = time.process_time()
            feature_matrix(ltd, track, twin.spec)
            t_feat.append(time.process_time() - c4)
        ltd_s, tot, feat = min(t_ltd), min(t_assess), min(t_feat)
        name = folder.rstrip("/").split("/")[-1]
        split = "/".join(f"{1e3 * min(p[k] for p in t_parts):.3f}" for k in range(3))
        print(
            f"{name:>18} {twin.engine:>7} {ltd_s * 1e3:8.1f} {tot * 1e3:10.3f} "
            f"{100 * tot / ltd_s:10.2f}% {100 * feat / ltd_s:8.2f}% "
            f"{100 * max(tot - feat, 0.0) / ltd_s:6.2f}% {100 * min(t_again) / ltd_s:6.2f}% "
            f"{min(t_table) * 1e3:11.2f} {split:>31}"
        )
    print(
        "LTD = the whole railtwin.ltd.simulate call, assess = DigitalTwin.assess on its result, "
        "both in CPU time of this process, best of the alternating runs (a loaded machine "
        "slows both; the best run is the least disturbed); features = "
        "railtwin.chain.feature_matrix alone after another LTD run, rest = assess less the "
        "features (prediction, std, flags, limits), both as shares of the LTD run; engine "
        "'native' = one compiled call (LS-SVM, SVR, RBF GP, LS-SVM-ARD), 'python' = the kernel "
        "features then the numpy predictor (Matern GP); table() is extra, built only when a "
        "table is wanted; in the call = DigitalTwin.last_timings of the same assess calls (wall "
        "time, best of each part): the features, the prediction with its verdict, and the rest "
        "(the Python around the compiled call)"
    )


if __name__ == "__main__":
    main()
