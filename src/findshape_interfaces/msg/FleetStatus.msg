# The sim's status (`status`, std_msgs/String JSON; fields in findshape_ros.ros_common
# STATUS_FIELDS), typed, so `ros2 topic echo --field` and plotting tools reach every field.
# The collect node publishes it on `status_typed`.
string STATE_WAITING="waiting"
string STATE_RUNNING="running"
string STATE_DONE="done"

builtin_interfaces/Time stamp  # when the sim published the status (wall clock)
string run_id                  # random id of the sim process (changes when it restarts)
string state                   # waiting | running | done
string message                 # a human-readable line
string step_mode               # lockstep | rate
uint32 num_agents

# the current instruction and what was understood of it
Reading reading
string task_text    # the task's targets in plain English
Reading refusal     # the last refused instruction (id '' if none)

# the episode under way
int32 episode       # from 0
uint32 step
uint32 max_steps
uint32 targets_left
uint32 collected
uint32 pickups
bool success        # true once every target is collected; false while running or timed out

# finished episodes
uint32 episodes_done
Episode last_episode       # episode -1 if none yet
Episode[] recent_episodes  # the last few, oldest first

# bad input
string error        # the last bad input, in words ('' if none)
uint32 error_count
