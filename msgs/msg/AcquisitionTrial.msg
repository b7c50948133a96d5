# The outcome of one skewering attempt (for the bandit and for study logs).
builtin_interfaces/Time stamp
string food
# FoodItem environment constant.
uint8 environment
# AcquisitionTarget action constant.
uint8 action
bool success
float32 peak_force_n
# The item the attempt went for (AcquisitionTarget.item_id).
string item_id
# Who decided `success`: arm control's food-on-fork weight check, or the person (the web
# page's "on the fork / missed"). A person's verdict repeats the stamp of the trial it
# overrides, and overrides it for learning.
uint8 DECIDED_BY_FORCE_CHECK=0
uint8 DECIDED_BY_PERSON=1
uint8 decided_by
