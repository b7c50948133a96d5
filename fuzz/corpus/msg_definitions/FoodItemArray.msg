# Every food item seen in one RgbdFrame.
# header: the stamp and frame of the RgbdFrame it came from.
std_msgs/Header header
FoodItem[] items
Plate plate
