"""The URDF models shipped with dobac_pin, installed as the package ``dobac_pin.urdf``."""
