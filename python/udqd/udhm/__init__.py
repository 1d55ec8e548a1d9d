"""The user selection model (UDHM; paper §3, docs/design.md §6).

After a MAP-Elites iteration the archive's elites are projected to 2-D with
t-SNE (:func:`project`, :mod:`udqd.udhm.tsne`); a projection model T̂, two
GP regressions from an elite to each t-SNE coordinate, is fit to those
pairs (:class:`ProjectionModel`, :mod:`udqd.udhm.projection`); the user's
selection splits the archive into selected S and deselected S̄, and the
drift d(x) ∈ [0, 1] of any candidate x says how much nearer T̂(x) lies to
S̄ than to S on the map (:class:`Decision`, :mod:`udqd.udhm.decision`).
Chained decisions adjust the objective by their scoring rules: the
paper's weighted penalty or a weight-free one (:mod:`udqd.udhm.rules`),
combined over the chain by :func:`penalized_objective`
(:mod:`udqd.udhm.penalty`).

A decision models either the genomes (``space="genome"``, the paper) or the
elites' behaviour descriptors (``space="behaviour"``, e.g. the maze tasks'
resampled paths and trajectories, docs/design.md §8): t-SNE, the GPs and the
drift then all work on descriptors, and a candidate is scored by what it does.

Large archives (thousands of elites): T̂'s hyperparameters come from a
subsample above :data:`EXACT_FIT_LIMIT` elites, and new elites can be
placed on an existing map (:func:`place_on_map`); docs/model-scale.md.
"""

from .decision import SPACES, Decision, archive_drift
from .projection import EXACT_FIT_LIMIT, FIT_METHODS, SUBSAMPLE_SIZE, ProjectionModel, fit_method, mean_pairwise_distance
from .penalty import penalized_objective
from .rules import DRIFT_RESOLUTION, FEASIBLE_DRIFT, feasibility_objective, lexicographic_objective
from .tsne import place_on_map, project

__all__ = [
    "DRIFT_RESOLUTION",
    "EXACT_FIT_LIMIT",
    "FEASIBLE_DRIFT",
    "FIT_METHODS",
    "SPACES",
    "SUBSAMPLE_SIZE",
    "Decision",
    "ProjectionModel",
    "archive_drift",
    "feasibility_objective",
    "fit_method",
    "lexicographic_objective",
    "mean_pairwise_distance",
    "penalized_objective",
    "place_on_map",
    "project",
]
