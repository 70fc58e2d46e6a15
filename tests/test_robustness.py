"""The name under which tests/test_fmu_state.py (and the child process it starts) imports the
harness: it re-exports what that file uses from tests/fmi2_harness.py and holds no tests.

The robustness tests themselves, one concern a file:

- tests/test_robustness_values.py: NaN and +-inf for every settable Real, impossible parameters;
- tests/test_robustness_variables.py: unknown and wrongly typed value references, outputs and
  fixed parameters that cannot be set;
- tests/test_robustness_stepping.py: bad step sizes, wrong communication points, stopTime,
  bad experiment set-ups;
- tests/test_robustness_call_sequence.py: every function in every reachable state against the
  standard's table;
- tests/test_robustness_c_api.py: version and platform, NULL pointers, undeclared log
  categories;
- tests/test_robustness_limits.py: the plant beyond a stiffness model's range and beyond
  sigma_ult.
"""

from fmi2_harness import (  # noqa: F401  (re-exported; the fixtures are used by name)
    BIG_FORCE,
    Instance,
    Library,
    controller_lib,
    drive,
    lib,
    make,
    plant_lib,
    refused,
)
