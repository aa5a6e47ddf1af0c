"""Models and motions pickle in proportion to their arrays, and the same after use.

docs/design.md, "Scale": what crosses to a worker process is a model's settings and learned
arrays (the robot as its recipe), never a cache; an unpickled object computes what the original
does.
"""

from __future__ import annotations

import dataclasses
import pickle
import warnings

import numpy as np
import pytest

from phasemp.datasets import strokes
from phasemp.errors import PhasempWarning
from phasemp.generation import plan
from phasemp.recognition import PhaseEstimator, fit_library

OVERHEAD = 16_000  # [bytes] of names, settings and pickle framing per object, at most


def _array_bytes(obj: object, seen: set[int] | None = None) -> int:
    """Bytes of the distinct numpy arrays an object pickles (attributes, fields, containers)."""
    seen = set() if seen is None else seen
    if id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return obj.nbytes
    if isinstance(obj, dict):
        children = list(obj.values())
    elif isinstance(obj, (list, tuple)):
        children = list(obj)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        children = [getattr(obj, f.name) for f in dataclasses.fields(obj)]
    elif hasattr(obj, "__dict__") and type(obj).__module__.startswith("phasemp"):
        state = obj.__getstate__()  # what pickling keeps: caches a class leaves out do not count
        children = list(state.values()) if isinstance(state, dict) else [state]
    else:
        return 0
    return sum(_array_bytes(child, seen) for child in children)


def _size(obj: object) -> int:
    return len(pickle.dumps(obj))


@pytest.fixture(scope="module")
def split():
    return strokes(seed=7, n_classes=3, n_train_per_class=6, n_test_per_class=2)


@pytest.fixture(scope="module")
def library(split):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhasempWarning)  # which profiles a class keeps
        return fit_library({label: split.by_label(label) for label in split.labels})


@pytest.fixture(scope="module")
def estimator(split, library):
    settings = {"hidden": (8,), "window": 4, "max_iter": 10, "max_rows": 300}
    return PhaseEstimator(**settings, seed=0).fit(split.train, library)


@pytest.fixture(scope="module")
def motion(planar_promp, planar):
    return plan(planar_promp, planar)


def test_a_promp_pickles_its_arrays_and_no_more_even_after_sampling(library):
    promp = library.models[0]
    before, arrays = _size(promp), _array_bytes(promp)
    promp.sample(5, phase=np.linspace(0.0, 1.0, 11), rng=0)  # computes the covariance factor
    assert _size(promp) == before
    assert arrays <= before <= arrays + OVERHEAD
    copy = pickle.loads(pickle.dumps(promp))
    np.testing.assert_array_equal(copy.mean_w_, promp.mean_w_)
    phase = np.linspace(0.0, 1.0, 7)
    np.testing.assert_array_equal(
        copy.sample(3, phase=phase, rng=1), promp.sample(3, phase=phase, rng=1)
    )


def test_a_library_pickles_in_proportion_to_its_arrays_and_recognises_the_same(library, split):
    record = split.test[0]
    y = record.y.copy()
    y[::3, 0] = np.nan  # recognition caches factors per pattern of missing entries
    before, arrays = _size(library), _array_bytes(library)
    expected = library.recognize(record.t, y, "filter")
    assert _size(library) == before
    objects = 3 * (1 + library.n_classes)  # the library, its evidence, the models, ...
    assert arrays <= before <= 1.05 * arrays + objects * OVERHEAD
    again = pickle.loads(pickle.dumps(library)).recognize(record.t, y, "filter")
    np.testing.assert_array_equal(again.class_posterior, expected.class_posterior)
    np.testing.assert_array_equal(again.phase_posterior, expected.phase_posterior)


def test_a_phase_estimator_leaves_what_it_remembers_out_of_its_pickle(estimator, split):
    record = split.test[1]
    before, arrays = _size(estimator), _array_bytes(estimator)
    estimator.estimate(record.t, record.y)  # remembers the history for the next call
    assert _size(estimator) == before
    assert arrays <= before <= arrays + OVERHEAD
    copy = pickle.loads(pickle.dumps(estimator))
    np.testing.assert_array_equal(
        copy.predict(record.t, record.y), estimator.predict(record.t, record.y)
    )
    np.testing.assert_array_equal(
        copy.estimate(record.t, record.y), estimator.predict(record.t, record.y)
    )


def test_a_motion_pickles_its_arrays_and_its_robot_by_reference(motion, planar):
    before, arrays = _size(motion), _array_bytes(motion)
    motion.sample(1000.0)  # caches the ProMP with the motion's weights
    assert _size(motion) == before
    assert before <= arrays + 4 * OVERHEAD
    copy = pickle.loads(pickle.dumps(motion))
    assert copy.robot is planar  # unpickled in this process: the robot itself
    assert copy.profile == motion.profile and dict(copy.stats) == dict(motion.stats)
    np.testing.assert_array_equal(copy.sample(500.0).qddd, motion.sample(500.0).qddd)
