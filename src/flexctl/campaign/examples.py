"""Ready-to-run example campaign specs (``flexctl campaign example NAME``).

The ETS-VI examples use the LQG / wheel control modes once they exist in
:data:`flexctl.ets6.modes.MODES`, and the PD baselines (``pd``, ``pd-wheel``) until then.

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

ETS6 = """\
# ETS-VI closed loop, {title}: {runs} runs of the 2500 s scenario (steps of 0.1, -0.1, 0 deg
# on every axis at 300 s intervals), thruster forces dispersed +-10 % (1 sigma) and sensor
# noise drawn per run from its own seed. Runs with the same configuration go through the
# simulator's batch axis, one batch per chunk. Run with:
#   flexctl campaign run {name}.toml --out {name}
[campaign]
name = "{name}"
kind = "ets6"
runs = {runs}
seed = 20261213
chunk_size = 125                # one batch of 125 runs: ~0.6 GB of telemetry per worker

[base]
mode = "{mode}"{mode_note}
integrator = "exact"            # "exact" (ZOH, event-driven), "rk-gill" or "adaptive"
duration_s = 2500.0
thruster_force_sigma = 0.10     # relative 1-sigma of each thruster's force
sensor_noise = true             # Earth sensor / RIGA noise
settle_s = 150.0                # settled metrics leave out 150 s after each command change

[metrics]
keep = ["roll_error_settled_max", "pitch_error_settled_max", "yaw_error_settled_max",
        "roll_error_rms", "pitch_error_rms", "yaw_error_rms",
        "roll_overshoot", "pitch_overshoot", "yaw_overshoot",
        "pointing_stability", "thruster_on_time", "max_wheel_speed", "bounded"]

[requirements.bounded]
[requirements.pitch_error_settled_max]
max = 0.01                      # deg
[requirements.pointing_stability]
max = 0.001                     # deg/s

[series]
channels = ["roll_error", "pitch_error", "yaw_error"]
every = 40                      # one sample per 10 s
"""


def _ets6_example(name: str, want_mode: str, fallback: str, title: str) -> str:
    from flexctl.ets6.modes import MODES

    if want_mode in MODES:
        mode, note = want_mode, ""
    else:
        mode = fallback
        note = f"                 # {want_mode!r} is not a mode yet; {fallback!r} is the baseline"
    return ETS6.format(name=name, mode=mode, mode_note=note, runs=1000, title=title)


#: Example names.
EXAMPLES: tuple[str, ...] = ("balloon-sweep", "ets6-lqg", "ets6-wheel")


def example_text(name: str) -> str:
    """Return the example spec ``name``; raise :class:`ParameterError` if it is not available."""
    if name == "balloon-sweep":
        return BALLOON_SWEEP
    if name == "ets6-lqg":
        return _ets6_example(name, "lqg", "pd", "LQG mode")
    if name == "ets6-wheel":
        return _ets6_example(name, "wheel", "pd-wheel", "reaction-wheel mode")
    raise ParameterError("NAME", name, "must be one of " + ", ".join(EXAMPLES))
