# A batch of transforms.
geometry_msgs/TransformStamped[] transforms
