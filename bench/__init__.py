"""Closed-loop test bench joining ``controller`` and ``plant``, and the ``hhb`` command line.

Laid out by job (``tests/test_boundaries.py`` enforces who may import whom):

| where | what | may import |
|---|---|---|
| ``bench/*.py`` | the closed loop: cycles, driver, loop, logs, metrics, figures, ``simulate`` | no sub-package |
| ``bench/replay/`` | HIL-style replay of logs into a fresh controller, fault injection | closed loop |
| ``bench/tuning/`` | calibration sweeps and tuning | closed loop |
| ``bench/scenarios/`` | scenario files run as tests (reports, JUnit XML) and transition coverage | closed loop |
| ``bench/campaign/`` | the robustness campaign on generated trips (``hhb campaign``) | closed loop |
| ``bench/optimum/`` | deterministic DP optimum of a cycle and its closed-loop follower (``hhb optimum``) | closed loop |
| ``bench/cli/`` | the ``hhb`` command line, one module per command group | everything |

All of them may import ``controller``, ``plant`` and ``calibrations``. A sub-package other than
``cli`` imports the closed loop and itself, never another sub-package; new jobs get a folder of
their own under the same rule.
"""  # noqa: E501 (the table)

from controller import _native

_native.activate("bench", __path__)  # the tick loop and the driver, compiled (bench.native)
