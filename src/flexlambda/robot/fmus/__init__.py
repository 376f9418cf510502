"""Building the robot's FMUs from the adapters in fmus/ and packing its .ssp."""
