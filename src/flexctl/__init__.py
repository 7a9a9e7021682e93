"""flexctl: attitude-control design and simulation for flexible and suspended space platforms.

The package is organised in two layers:

* numerical kernels (pure functions on NumPy arrays, SI units, no I/O, no plotting), and
* user-facing objects built from frozen, validated parameter dataclasses.

Analyses return data objects; plotting, the CLI and the web app are thin layers over them.
Sub-packages are imported explicitly (``from flexctl.rlocus import root_locus_map``); importing
``flexctl`` itself is cheap and has no side effects.
"""

from flexctl.errors import FlexctlError, ParameterError

__all__ = ["FlexctlError", "ParameterError", "__version__"]
__version__ = "0.1.0"
