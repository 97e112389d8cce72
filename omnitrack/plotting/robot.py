"""A schematic of the robot: platform, wheels, center C and mass center C0."""

__all__: list = []
