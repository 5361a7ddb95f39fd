# aca-gym fly --input gamepad (pygame joystick indices; an axis reads -1..1).
# Layout of a common dual-stick pad (SDL's Xbox/PS mapping): left stick = axes 0 (x) / 1 (y),
# right stick = axes 2 (x) / 3 (y) -- "mode 2": left stick up/down = climb/descend, right stick = tilt.
dead_zone: 0.1          # share of the travel around the centre that reads 0
axis_vz: 1              # left stick up/down
invert_vz: true         # stick up reads negative: climb
axis_roll: 2            # right stick left/right (right = toward -y)
invert_roll: false
axis_pitch: 3           # right stick up/down
invert_pitch: true      # stick forward reads negative: toward +x
button_shield: 0        # A / cross
button_reset: 1         # B / circle
button_camera: 2        # X / square
button_quit: 3          # Y / triangle
