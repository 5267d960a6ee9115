"""Character animation: clips blended by an animator, retargeting, and inverse kinematics."""
