"""Checks of working arrays that are kept between calls (per thread)."""

from __future__ import annotations

import concurrent.futures
from collections.abc import Callable, Sequence


def check_alone_then_in_two_threads(
    check: Callable[..., object], calls: Sequence[tuple], repeats: int
) -> None:
    """``check(*call)`` for every call twice over in this thread (each call reusing the
    arrays the one before left), then ``repeats`` times over in two threads at once."""
    for call in [*calls, *calls]:
        check(*call)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        for result in [pool.submit(check, *call) for call in list(calls) * repeats]:
            result.result()
