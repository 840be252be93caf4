"""Controller tuning on python-control: plant sources, experiment fits, design rules, discrete
checks, predicted responses and step metrics. Gains are parallel-form PID (host.tuning.gains.PID) in
the plant's units; on a plant from host.tuning.plant (counts per PWM unit) they are the firmware's
units.

Modules: plant (plant sources), fopdt (reaction curve), relay (Astrom-Hagglund), zn (tables),
coefficient_match (seed 004's table 1), pole_placement, margin (pidtune-like), discrete (sampled
loop at the firmware rate), predict (time-stepped firmware PID + saturation + encoder
quantisation), metrics (step-response figures).
This package module itself imports nothing heavy, so the CLI can list the methods without loading
python-control.
"""

# the design methods `hilbridge tune` runs by default
METHODS = ("zn-open", "zn-closed", "relay", "pole", "margin")
# run when named: the seed's own rule, reproduced (its zeros do not depend on the plant)
SEED_METHODS = ("coefficient-match",)
ALL_METHODS = METHODS + SEED_METHODS
