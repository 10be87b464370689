"""The optimum: deterministic dynamic programming over a drive cycle on the plant's own
component laws (``hhb optimum``), and a follower that replays its schedule in the closed loop.

| module | what |
|---|---|
| :mod:`bench.optimum.model` | the quasi-static, backward-facing plant (vectorised component laws) |
| :mod:`bench.optimum.dp` | state grid, controls, Bellman recursion, forward pass |
| :mod:`bench.optimum.run` | ``hhb optimum`` as a library: set-up checks, optimum.json, figures |

Imports the closed loop (``bench/*.py``), ``plant`` and ``controller``; no other sub-package.
"""
