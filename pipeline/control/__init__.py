"""Motion control: the repulsive field, the EKF/particle filters and the closed-loop simulator."""
