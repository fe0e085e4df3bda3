"""Outcome types cross process boundaries intact (od-bench's worker pool pickles exceptions)."""

import pickle
from concurrent.futures import ProcessPoolExecutor

import pytest

from od_grasp_planner.outcomes import ErrorCode, InvalidInput


def _refuse() -> None:
    raise InvalidInput(ErrorCode.UNKNOWN_OBJECT, "unknown object 'x'")


def test_invalid_input_survives_pickling_with_its_code():
    again = pickle.loads(pickle.dumps(InvalidInput(ErrorCode.NO_OBJECTS, "the table is empty")))
    assert isinstance(again, InvalidInput) and again.code == ErrorCode.NO_OBJECTS
    assert str(again) == "the table is empty"


def test_invalid_input_raised_in_a_worker_reaches_the_caller():
    # Regression: the pool's result thread died unpickling it, and the caller waited for ever.
    with ProcessPoolExecutor(max_workers=1) as pool, pytest.raises(InvalidInput, match="unknown object 'x'"):
        pool.submit(_refuse).result(timeout=60)
