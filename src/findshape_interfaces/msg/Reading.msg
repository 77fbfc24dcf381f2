# What the language node understood an instruction to ask for, or why it refused it
# (the JSON on `reading` and `refused`, findshape_sim.reading.Reading). An empty id: none.
string id           # instruction_id of the normalised text (12 hex digits)
string instruction  # the instruction, normalised
string words        # "collecting: red boxes, blue balls", or "refused: <reason>"
Kind[] kinds        # every kind the task asks for; empty when refused
bool refused
string reason       # why it was refused ('' when accepted)
