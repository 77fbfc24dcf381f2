# One kind of object: a colour and a shape, as the reader names them.
string color  # red | blue | green | yellow
string shape  # ball | box
