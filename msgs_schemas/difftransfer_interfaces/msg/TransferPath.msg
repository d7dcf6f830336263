# The path of sub-tasks of one transfer: every attempt, accepted or rejected, in order.
std_msgs/Header header
string task
string method
float64[] delta_target
PathHop[] hops
