//! hardware abstraction traits for a SUR's thrusters, servos, IMU and obstacle feed
