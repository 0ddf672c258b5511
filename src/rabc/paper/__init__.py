"""The paper's two examples (§IV), as data."""

from . import example1, example2

__all__ = ["example1", "example2", "EXAMPLES"]

EXAMPLES = {1: example1, 2: example2}
