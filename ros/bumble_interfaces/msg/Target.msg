# An object bumble selected in a camera image, with what bumble back-projected from depth.
std_msgs/Header image_header          # stamp and optical frame of the colour image it was segmented in
geometry_msgs/PointStamped point      # the object's centroid in `map`
bool point_valid                      # false when no mask pixel had valid depth
float64 distance_m                    # horizontal distance base → nearest valid point (NaN: unknown)
sensor_msgs/RegionOfInterest bbox     # the mask's bounding box in the image
uint32[] mask_rle                     # the mask: alternating runs of 0s and 1s over the image's pixels, row-major, starting with 0s
uint32 valid_points                   # mask pixels with valid depth
uint32 invalid_points                 # mask pixels with invalid depth
