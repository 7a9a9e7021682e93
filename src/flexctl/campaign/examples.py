"""Ready-to-run example campaign specs (``flexctl campaign example NAME``).

Each example is TOML text that :func:`flexctl.campaign.spec.parse_spec_text` accepts as is.
"""

from __future__ import annotations

from flexctl.errors import ParameterError

__all__ = ["EXAMPLES", "example_text"]

BALLOON_SWEEP = """\
# Balloon telescope: swing compensator (K1, K2, K3) against the swing frequency.
# The fast swing frequency sqrt(M g r / I_G) moves with the gondola inertia I_G; the gondola
# mass M is dispersed on top of the grid. Run with:
#   flexctl campaign run balloon-sweep.toml --out balloon-sweep
[campaign]
name = "balloon-sweep"
kind = "balloon-linear"
runs = 120                      # a multiple of the 120 grid points (2 x 4 x 3 x 5)
seed = 20261213
chunk_size = 10

[base]
preset = "30cm"                 # 30 cm telescope: I_T = 10, I_G = 200 kg m^2, l = 20 m, ...
form = "full"                   # double-pendulum loop ("simplified": l >> r)
kc = 5.0                        # loop gain
compensator = true

[sweep]
method = "grid"
[sweep.parameters.K1]
values = [0.2, 0.5]
unit = "rad/s"
[sweep.parameters.K2]
values = [9.0, 16.0, 25.0, 36.0]
unit = "rad^2/s^2"
[sweep.parameters.K3]
values = [0.3, 0.5, 0.7]
unit = "1"
[sweep.parameters.I_G]          # fast swing 4.4 ... 3.4 rad/s
low = 150.0
high = 250.0
num = 5
unit = "kg m^2"

[dispersions.M]
distribution = "normal"         # mean: the preset's 300 kg
sigma = 15.0
unit = "kg"

[metrics]
keep = ["stable", "swing_damping", "min_damping", "max_real_pole", "error_db_at_pendulum",
        "swing_frequency"]

[requirements.swing_damping]    # the swing branch bent into the left half plane
min = 0.005
[requirements.error_db_at_pendulum]   # rejection at the long-period line pendulum
max = -10.0
"""

#: Example name -> spec text, or None for an example whose kind is not available yet.
EXAMPLES: dict[str, str | None] = {
    "balloon-sweep": BALLOON_SWEEP,
    "ets6-lqg": None,
    "ets6-wheel": None,
}


def example_text(name: str) -> str:
    """Return the example spec ``name``; raise :class:`ParameterError` if it is not available."""
    if name not in EXAMPLES:
        raise ParameterError("NAME", name, "must be one of " + ", ".join(sorted(EXAMPLES)))
    text = EXAMPLES[name]
    if text is None:
        raise ParameterError(
            "NAME",
            name,
            "is not available yet: the ETS-VI campaign kind needs the flexctl.ets6 closed-loop "
            "simulator, which has not landed",
        )
    return text
