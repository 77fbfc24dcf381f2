# One finished episode, as the sim's status lists it. episode -1: none.
int32 episode
string instruction
uint32 steps
uint32 collected  # target objects picked up
uint32 pickups    # objects of any kind picked up
bool success      # every target collected (false: timed out or stopped)
