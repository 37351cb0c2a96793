"""The bottom layer: plain value checks every library package may import.

``common`` imports nothing of robosphere; ``evolution``, ``agents``, ``modules``,
``negotiation``, ``ecosystem``, ``envs`` and ``experiments`` all may import it
(``tests/test_import_direction.py``). Keep it to small, dependency-light functions.
"""

from common.checks import (NotANumber, bool_for_number, finite, finite_rows, no_bool_numbers, nonempty_text, number,
                           point2, positive)

__all__ = ["NotANumber", "number", "finite", "positive", "point2", "finite_rows", "bool_for_number",
           "no_bool_numbers", "nonempty_text"]
