# aca-gym fly --input keyboard: how held keys become stick.
# 0: a held key gives full stick at once (what the issue asks; flown under xvfb and it is controllable,
# since the vehicle's attitude loop already smooths the step).  > 0: the stick grows from 0 to full over
# this many seconds while the key is held (gentler taps for fine positioning).
ramp_seconds: 0.0
