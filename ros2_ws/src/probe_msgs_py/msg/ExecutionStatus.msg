# State of the probe driver while it executes (or refuses) a plan.

uint8 STATE_IDLE=0               # no plan running; probes hold still
uint8 STATE_EXECUTING=1          # a plan is running
uint8 STATE_SUCCEEDED=2          # the last plan finished
uint8 STATE_CANCELLED=3          # the last plan was stopped by /cancel
uint8 STATE_REJECTED=4           # a plan was refused before any motion (see message)
uint8 STATE_FAILED=5             # motion stopped on an error (see message)

std_msgs/Header header           # stamp of this status
uint8 state
string plan_id                   # plan concerned ("" when none)
int32 step_index                 # 0-based index of the current step, -1 when none
int32 step_count                 # number of steps in the plan
float64 step_progress            # progress within the current step [0, 1]
float64 progress                 # progress over the whole plan [0, 1]
string message                   # human-readable reason (rejection, failure, cancel)
