"""pyribs's archive-test fixtures (tests/archives/conftest.py of
icaros-usc/pyribs, commit cac4d9d5, MIT licence: LICENSE_pyribs.txt), cut to
the grid and CVT archives, with udqd's pyribs-compatible archives in place of
pyribs's and ``types.SimpleNamespace`` in place of ``box.Box``.

Each test that does not pass on udqd's archives is marked here, with why
(docs/pyribs.md lists them too).
"""

from types import SimpleNamespace

import numpy as np
import pytest

from udqd.pyribs import CVTArchive, GridArchive

#: Tests of the vendored files that fail on udqd's archives, and why.
EXPECTED_FAILURES = {
    "test_kdtree_query_kwargs": "udqd finds the nearest centroid by Euclidean distance only; "
                                "kdtree_query_kwargs p=1 (Manhattan) is refused with a ValueError",
    "test_cosine_distance": "udqd finds the nearest centroid by Euclidean distance only; "
                            "sklearn_nn_kwargs metric='cosine' is refused with a ValueError",
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        name = item.originalname if hasattr(item, "originalname") else item.name
        if item.path.parent.name == "pyribs_compat" and name in EXPECTED_FAILURES:
            item.add_marker(pytest.mark.xfail(reason=EXPECTED_FAILURES[name], strict=True))


@pytest.fixture(params=["scipy_kd_tree", "brute_force", "sklearn_nn"])
def nearest_neighbors(request):
    """Nearest neighbors method in CVTArchive."""
    return request.param


@pytest.fixture(params=["single", "batch"])
def add_mode(request):
    """Single or batch add."""
    return request.param


def get_archive_data(name, *, dtype=np.float64):
    """Returns data to use for testing each archive (pyribs's helper).

    There will always be an empty 2D archive, as well as a 2D archive with a
    single solution added to it. This solution will have a value of [1, 2, 3],
    its objective value will be 1.0, and its measures will be [0.25, 0.25].
    """
    # pylint: disable = possibly-unused-variable
    solution = np.array([1.0, 2.0, 3.0])
    objective = 1.0
    measures = np.array([0.25, 0.25])

    if name == "GridArchive":
        cells = 10 * 20
        archive = GridArchive(
            solution_dim=len(solution),
            dims=[10, 20],
            ranges=[(-1, 1), (-2, 2)],
            solution_dtype=dtype,
            objective_dtype=dtype,
            measures_dtype=dtype,
        )
        archive_with_elite = GridArchive(
            solution_dim=len(solution),
            dims=[10, 20],
            ranges=[(-1, 1), (-2, 2)],
            solution_dtype=dtype,
            objective_dtype=dtype,
            measures_dtype=dtype,
        )
        grid_indices = (6, 11)
        int_index = 131
    elif name.startswith("CVTArchive-"):
        cells = 4
        cur_nn = name.removeprefix("CVTArchive-")
        centroids = [[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]]
        centroid = [0.5, 0.5]
        archive = CVTArchive(
            solution_dim=len(solution),
            centroids=centroids,
            ranges=[(-1, 1), (-1, 1)],
            nearest_neighbors=cur_nn,
            solution_dtype=dtype,
            objective_dtype=dtype,
            measures_dtype=dtype,
        )
        archive_with_elite = CVTArchive(
            solution_dim=len(solution),
            centroids=centroids,
            ranges=[(-1, 1), (-1, 1)],
            nearest_neighbors=cur_nn,
            solution_dtype=dtype,
            objective_dtype=dtype,
            measures_dtype=dtype,
        )
    else:
        raise ValueError(f"Unknown name {name}")

    archive_with_elite.add_single(solution, objective, measures)
    return SimpleNamespace(**locals())
