"""A run's paths flown by a vehicle model: tracking on a multirotor under its SE(3) controller."""
