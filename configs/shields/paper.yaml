# The paper's literal filter (Sections IV-V): constraint on p(tau), at most d = 3 constraints, the last
# iterate applied even if a collision is still predicted, predicting with Eq. 13.  Used by the tau sweep (Fig. 4).
tau: 1.25
step: 0.02
margin: 0.05
margin_mode: offset    # grown by r; c = n^T p_col + margin
constraint_time: tau
max_constraints: 3
normal: facet
fallback: last
fd_step: 0.001
R: null
intervention_penalty: 0.0
model_structure: eq13   # the paper's Eq. 13 (configs/models/eq13/)
horizon_per_half_rise: 0.0       # tau as given, however slow the vehicle's tilt (the paper's filter)
return_paths: false
disturbance_observer: false      # the paper's model as it is
