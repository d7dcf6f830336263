# One transferStep attempt of the path search: a candidate sub-task and what it cost.
uint32 hop_index            # order of the attempt in the run
float64[] delta             # the sub-task's object base pose change (6)
uint32 iterations           # gradient iterations this attempt used
float64 loss                # L_task after the attempt (task unit squared)
float64 distance            # d after the attempt (task unit)
bool accepted               # the attempt succeeded and the path continues from it
float64 q_value             # the Q-network's estimate (-r) when the candidate was chosen
