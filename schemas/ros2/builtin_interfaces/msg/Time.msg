# A point in time: whole seconds plus nanoseconds.
int32 sec
uint32 nanosec
