"""The plant around the controller: sensing, estimation, allocation, actuation and air, one
module per effect (``layout.STAGES``), composed by ``pipeline``; ``config`` holds the
user-facing keys of the ``[plant]`` table and their validation."""

import importlib

from . import layout

# Every stage claims its slots now, in one order, whichever module was asked for first.
for _stage in layout.STAGES:
    importlib.import_module(f".{_stage}", __name__)
