# aca-gym fly --input keyboard: how held keys become stick.
# 0: a held key gives full stick at once (the default).  > 0: the stick grows from 0 to full over this many
# seconds while the key is held and drops to 0 on release (gentler taps for fine positioning).
ramp_seconds: 0.0
