"""What Gazebo was in the paper: maps, social-force crowd, robot, lidar (batched torch)."""
