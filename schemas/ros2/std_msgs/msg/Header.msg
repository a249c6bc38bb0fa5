# Time and coordinate frame of the data in a stamped message.
builtin_interfaces/Time stamp
string frame_id
