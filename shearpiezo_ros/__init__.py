"""ROS 2 package shearpiezo_ros: PPF vibration control of a shear-piezo sandwich beam."""
