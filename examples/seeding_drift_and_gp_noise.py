"""Seeding's drift at a mutation distance of 0 against the GPs' noise
(docs/results/README.md, "Seeding's drift and the GP's noise").

A seeded elite that does not move keeps the drift the selection model gives
it. This refits the two GPs of a control decision with the noise variance
fixed (length scales and signal variances as fitted) and prints the
selected elites' own median drift, with the GPs' residual at their
training points. Each (replicate, exit) takes a control first iteration
(2048 generations) and a fit: about half a minute.

    python examples/seeding_drift_and_gp_noise.py [--replicates 0 3] [--exits 1 2] [--generations 2048]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.spatial.distance import cdist

from udqd.experiments import runs
from udqd.map_elites import MapElites
from udqd.session import DesignSession
from udqd.udhm import ProjectionModel
from udqd.users import ExitSelector

NOISE = (0.01, 1.0, 10.0, 100.0)


def predictions(model, noise):
    """The GPs' predictions at their own training genomes with the noise
    variance fixed at ``noise`` (everything else as fitted): the model
    rebuilt from its arrays with that noise, through scikit-learn, which
    refits the GPs with the stored hyperparameters held fixed (its
    ``alpha``, made for the fitted noise, is not used on that path)."""
    fixed = ProjectionModel.from_arrays(dict(model.to_arrays(), noise=np.full(2, noise)))
    return fixed.predict_sklearn(model.training_genomes)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--replicates", type=int, nargs="+", default=[0, 3])
    p.add_argument("--exits", type=int, nargs="+", default=[1, 2])
    p.add_argument("--generations", type=int, default=2048, help="first iteration (default: the paper's 2048)")
    args = p.parse_args()
    print("replicate exit noise_variance residual_rms seeds_median_drift")
    for rep in args.replicates:
        state = runs.first_iteration("control", rep, args.generations, 0)
        base = DesignSession.from_map_elites(MapElites.from_state(state, runs._task("control", rep)))
        for ex in args.exits:
            mask = ExitSelector(ex)(base.archive)
            if not mask.any() or mask.all():
                print(f"{rep} {ex}: nothing (or everything) leaves ring 1 through exit {ex}; skipped")
                continue
            dec = base.select(mask, variant="none")
            y = dec.coords
            for noise in (float(dec.model.noise.max()),) + NOISE:
                pred = predictions(dec.model, noise)
                ds, dd = cdist(pred, y[mask]).min(1), cdist(pred, y[~mask]).min(1)
                drift = ds / (ds + dd)
                rms = float(np.sqrt(np.mean((pred - y) ** 2)))
                print(f"{rep} {ex} {noise:.3g} {rms:.3g} {np.median(drift[mask]):.3g}", flush=True)


if __name__ == "__main__":
    main()
