# A span of time: whole seconds plus nanoseconds (nanosec < 1e9, added to sec).
int32 sec
uint32 nanosec
