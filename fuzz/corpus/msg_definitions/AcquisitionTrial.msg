# The outcome of one skewering attempt (for the bandit and for study logs).
builtin_interfaces/Time stamp
string food
# FoodItem environment constant.
uint8 environment
# AcquisitionTarget action constant.
uint8 action
bool success
float32 peak_force_n
